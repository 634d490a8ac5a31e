# The default controller with the tension limiter on at 100 N (the paper's comparison).
defaults:
  - default
  - _self_

limiter:
  enabled: true
  f_max: 100.0
