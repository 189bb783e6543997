# C++ baselines for bench/
