# One Moving AI .map file of a folder, with its .scen beside it: what maps.dir=DIR sweeps over.
# One Moving AI .map file of a folder with its scenario file beside it (<file>.scen, as the benchmark
# names them), one sampled scenario line: what `maps.dir=DIR` sweeps over (see conf/config.yaml):
#   python -m pipelines.train -m experiment=generalisation maps.dir=/data/my-maps
#   python -m pipelines.train map=movingai_dir map.file=/data/my-maps/den312d.map map.scen_sample=2
name: null
layout: null
file: ???
start: null
goal: null
scen: ${.file}.scen
scen_index: null
scen_sample: 0
moves: 4
