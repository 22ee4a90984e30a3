# The 8 leg sizes plus the hull's size (uniform scale, +-50 %) and the legs' density (+-75 %).
name: legs_hull_density
mapping: tanh
evolve: joint
bounds: {}
