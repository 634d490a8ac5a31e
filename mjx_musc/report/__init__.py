"""mjx_musc.report."""
