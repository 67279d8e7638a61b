"""Files of runs and steady states: HDF5 writing and loading (:mod:`.hdf5`) and run
configurations (:mod:`.config`). The layer above the solvers: it reads every kind of run."""
