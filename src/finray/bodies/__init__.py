"""Bodies on the grid: shapes (signed distances), deformation maps, rasterisation."""
