shakelab_add_test(sim_unit_tests
  SOURCES collision_test.cpp physics_test.cpp
  LIBS shakelab::sim)
