"""mjx_musc.protocol."""
