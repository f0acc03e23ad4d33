"""What every layer relies on and no user calls: atomic files, deferred interrupts, provenance,
compute-time accounting, the traceback switch."""
