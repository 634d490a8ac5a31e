"""mjx_musc.sim."""
