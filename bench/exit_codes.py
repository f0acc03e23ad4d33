"""The command line's exit codes (docs/reliability.md)."""

EXIT_CHECK_FAILED = 1  #: a metric outside its CI threshold, a check that failed
EXIT_BAD_INPUT = 2  #: bad input: one line naming the value and what is allowed
EXIT_RUN_FAILED = 3  #: a run failed (diverged, its controller raised, timed out or crashed its process)
EXIT_INTERRUPTED = 130  #: Ctrl-C (what ran until then is kept)
