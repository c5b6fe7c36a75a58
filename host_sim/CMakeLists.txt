# Simulator (Simbody plant, in-process runner): built when Simbody is found.
