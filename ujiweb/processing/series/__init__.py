"""A trial result's angle series as text (JSON, CSV) and binary files (Arrow IPC, Parquet):
``formats`` builds them, ``services`` keeps the whole series' forms once built."""
