// mlr: Memory, Learning and Recognition. Include this for the whole C++ API.
#pragma once

#include "mlr/cpu.h"
#include "mlr/eigenspace.h"
#include "mlr/error.h"
#include "mlr/images.h"
#include "mlr/learn.h"
#include "mlr/opencv_pca.h"
#include "mlr/parallel.h"
#include "mlr/preprocess.h"
#include "mlr/recognizer.h"
#include "mlr/samples.h"
#include "mlr/version.h"
