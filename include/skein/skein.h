#pragma once
// skein: joint anchor-free localization and formation navigation of UAV swarms.
// Umbrella header: the whole public API.
#include "skein/controller.h"
#include "skein/crlb.h"
#include "skein/estimator.h"
#include "skein/frame.h"
#include "skein/geometry.h"
#include "skein/measurement.h"
#include "skein/scenario.h"
#include "skein/simulator.h"
#include "skein/sparse.h"
