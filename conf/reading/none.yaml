# @package algorithm
# No alternative reading: qpp's readings (docs/readings.md §8). See conf/reading/ for the alternatives.
{}
