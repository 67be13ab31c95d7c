"""Robot and room models (MJCF) and the data tables of the paper (semantics, vocabularies)."""
