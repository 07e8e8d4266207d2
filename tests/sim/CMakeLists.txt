shakelab_add_test(sim_unit_tests
  SOURCES collision_test.cpp drive_test.cpp observables_test.cpp queue_test.cpp ball_test.cpp physics_test.cpp run_test.cpp
          cli_test.cpp
  LIBS shakelab::sim)
# --- renderer tests (issue 5)
shakelab_add_test(sim_render_tests
  SOURCES render_test.cpp
  LIBS shakelab::sim)
# --- the simulation file: writer, readers, thin copies
shakelab_add_test(sim_file_tests
  SOURCES sim_file_test.cpp pairing_test.cpp scene_test.cpp
  LIBS shakelab::sim)
# Hand-made simulation files for the docs' pictures (not a test).
add_executable(make_demo_sim make_demo_sim.cpp)
target_compile_options(make_demo_sim PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(make_demo_sim PRIVATE shakelab::sim)
# --- PIV of rendered frames against the particles' velocity (issue 5)
shakelab_add_test(sim_piv_render_tests
  SOURCES piv_render_test.cpp
  LIBS shakelab::sim shakelab::piv)
# --- temporal symmetry of rendered granular scenes against particle truth (issue 16)
shakelab_add_test(sim_particle_symmetry_tests
  SOURCES particle_symmetry_test.cpp
  LIBS shakelab::sim)
# --- base plate detection on rendered simulations (issue 13)
shakelab_add_test(sim_base_tests
  SOURCES base_render_test.cpp
  LIBS shakelab::sim)
# --- parameter sweeps and the phase diagram (issue 12)
shakelab_add_test(sim_sweep_tests
  SOURCES sweep_test.cpp
  LIBS shakelab::sim)
shakelab_add_test(sim_sweep_cli_tests
  SOURCES sweep_cli_test.cpp
  LIBS shakelab::sim)
# The SLURM tests start and stop the one-node cluster (fixed ports): one at a time.
add_executable(sim_sweep_slurm_tests sweep_slurm_test.cpp)
target_compile_options(sim_sweep_slurm_tests PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(sim_sweep_slurm_tests PRIVATE shakelab_test_support GTest::gtest_main shakelab::sim)
add_dependencies(sim_sweep_slurm_tests shakelab)
gtest_discover_tests(sim_sweep_slurm_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 RESOURCE_LOCK slurm_local_cluster)
# --- issue 15: corrupted checkpoints, hostile scene values, interrupts, kill -9
shakelab_add_test(sim_hardening_tests
  SOURCES checkpoint_test.cpp
  LIBS shakelab::sim)
# --- the spatial re-sort of particles changes nothing (issue 14)
shakelab_add_test(sim_resort_tests
  SOURCES resort_test.cpp
  LIBS shakelab::sim)
