"""The study's specimen: building and compacting it (builder), its file layout (file_layout), and the cache of built specimens (cache)."""
