"""mjx_musc.model."""
