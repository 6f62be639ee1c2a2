# SimConfig overrides for the extra training towns of the third wave (benchmarks/make_more_train_towns.sh):
# more of the rare classes (trucks, persons, two-wheelers) so none is left with little to learn from. Town layout,
# rendering and drive are the defaults; the val (15) and held-out test towns (21, 22, 23) keep the default population.
population:
  moving_trucks: 10    # default 4
  pedestrians: 80      # default 40
  cyclists: 16         # default 8
  parked_bikes: 12     # default 6
