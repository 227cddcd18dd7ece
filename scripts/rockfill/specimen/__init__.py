"""The study's specimen: building and compacting it (builder), the contacts between its grains (grain_contacts), its file layout (file_layout), and the cache of built specimens (cache)."""
