# rangeflow run defaults. A graph's `settings:` overrides these, and command-line flags override
# both. Only the keys below are accepted; an unknown key is an error, not a silent no-op.

# Total budget of accounted memory: tiles in flight, edge buffers and hold buffers. When it is
# reached, data spills to `work` instead of growing. A byte size: 1GiB, 512MiB, 64M, 4096.
memory: 1GiB

# Worker threads, an integer of at least 1. Leave it unset to use all cores.
# threads: 2

# Directory for spill files, metrics.json and the run journal.
work: rangeflow-work

# Target size of one tile when a graph does not set `tile_rows`; sources pick the number of rows
# per tile from it. A byte size above 0.
tile_bytes: 4MiB

# Rows per tile, an integer of at least 1; when set it wins over `tile_bytes`.
# tile_rows: 64
