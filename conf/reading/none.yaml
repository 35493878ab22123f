# @package algorithm
# No alternative reading: SPEC's defaults (section 8). See conf/reading/ for the alternatives.
{}
