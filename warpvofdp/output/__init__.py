"""Output: the HDF5 file and XDMF sidecar, summary.json, the Rerun recording, the terminal progress line."""
