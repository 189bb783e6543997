// The --threads option of the bench/cpp probes: a comma-separated list of thread counts.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

inline std::vector<int> ParseThreads(const std::string& text) {
  std::vector<int> threads;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const int value = std::stoi(item);
    if (value < 1 || value > 256) throw std::invalid_argument("--threads: expected 1..256, got " + item);
    threads.push_back(value);
  }
  if (threads.empty()) throw std::invalid_argument("--threads: expected a list like 1,2, got '" + text + "'");
  return threads;
}
