# libsim: event-driven simulation (issue 4).
