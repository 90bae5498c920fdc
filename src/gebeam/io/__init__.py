"""File formats: model files, HDF5 results, VTK and CSV export."""
