"""The engines a case or a protocol runs on: the engine-neutral case format (case_format), our engine (rockfill_case_runner) and stock YADE (yade_case_runner, yade_oedometer, yade_entry)."""
