"""The result file: the HDF5 layout (written and read in one place), the description of every dataset, and the lock every writer holds."""
