"""What a run leaves behind: typed records with a schema version, written and read in one place.

- :mod:`~apvlm.records.episode`: the episode record (``episode.json``), its writer and its reader;
- :mod:`~apvlm.records.results`: the results lines of a sweep (``results.jsonl``) and their reader;
- :mod:`~apvlm.records.summary`: the one summariser of results lines (report and sweep page);
- :mod:`~apvlm.records.pose`, :mod:`~apvlm.records.grid`, :mod:`~apvlm.records.scene`: the poses,
  the run's grid and the table's markers, objects and table top, as records store them;
- :mod:`~apvlm.records.version`, :mod:`~apvlm.records.errors`: the schema version and the errors
  for records that cannot be read or were written in another version.
"""
