"""mjx_musc.runners."""
