"""What a run reads: the study parameters and protocols (params), and lab tables (labdata)."""
