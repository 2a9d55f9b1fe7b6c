"""The sample to try Footfall on: the sample walk over a terrain (:mod:`.walk_scene`), dressed as
a simple character (:mod:`.character`), built in the open file by *Add › Footfall Stairs
Sample* (``footfall.add_sample``). It imports nothing of Footfall's but ``addon.compat``, and
no Footfall code bakes or measures here: the tests, the demo and the benchmark build it too.
"""
