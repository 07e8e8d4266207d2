shakelab_add_test(sim_unit_tests
  SOURCES collision_test.cpp drive_test.cpp observables_test.cpp queue_test.cpp ball_test.cpp physics_test.cpp run_test.cpp
          cli_test.cpp
  LIBS shakelab::sim)
