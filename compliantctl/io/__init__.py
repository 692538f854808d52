"""File formats and units at the edge of the toolbox (plant files, catalogs, gain files)."""
