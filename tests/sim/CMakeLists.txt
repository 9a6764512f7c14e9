# tests/sim: the world and sensor simulator (lessmap::sim) and the lessmap-sim binary.
