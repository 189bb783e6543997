// mlr: Memory, Learning and Recognition. Include this for the whole C++ API.
#pragma once

#include "mlr/cpu.h"
#include "mlr/eigenspace.h"
#include "mlr/error.h"
#include "mlr/images.h"
#include "mlr/learn.h"
#include "mlr/memory.h"
#include "mlr/opencv_pca.h"
#include "mlr/parallel.h"
#include "mlr/preprocess.h"
#include "mlr/recognizer.h"
#include "mlr/recording.h"
#include "mlr/samples.h"
#include "mlr/schema.h"
#include "mlr/seed_layout.h"
#include "mlr/version.h"
