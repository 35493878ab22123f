# @package algorithm
# No ablation delta: the preset as it is.
{}
