# --- renderer tests (issue 5) ------------------------------------------------
shakelab_add_test(sim_render_tests
  SOURCES render_test.cpp
  LIBS shakelab::sim_render)
# --- end renderer tests (issue 5) --------------------------------------------
