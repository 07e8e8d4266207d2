#pragma once
// Umbrella header of libsim (event-driven simulation of vibrated granular mixtures).
#include "shakelab/sim/collision.hpp"
#include "shakelab/sim/dynamics.hpp"
#include "shakelab/sim/event_queue.hpp"
#include "shakelab/sim/fluid.hpp"
#include "shakelab/sim/observables.hpp"
#include "shakelab/sim/pairing.hpp"
#include "shakelab/sim/run.hpp"
#include "shakelab/sim/run_file.hpp"
#include "shakelab/sim/scene.hpp"
#include "shakelab/sim/sim_file.hpp"
#include "shakelab/sim/simulation.hpp"
