#pragma once
// skein: joint anchor-free localization and formation navigation of UAV swarms.
// Umbrella header: the whole public API, by layer (each layer uses only those above it).
#include "skein/core/error.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"
#include "skein/bounds/crlb.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/paper_model.h"
#include "skein/estimation/ml.h"
#include "skein/estimation/ekf.h"
#include "skein/estimation/localizer.h"
#include "skein/control/controller.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "skein/io/sweep.h"
#include "skein/sim/sweep.h"
