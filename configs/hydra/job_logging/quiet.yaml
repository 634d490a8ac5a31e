# Job logging of mjx-musc: warnings and errors of libraries to the terminal, plain
# format, no log file (the run directory holds the run's outputs).
version: 1
formatters:
  simple:
    format: '%(levelname)s %(name)s: %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stderr
root:
  level: WARNING
  handlers: [console]
disable_existing_loggers: false
