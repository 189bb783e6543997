"""mlr: Memory, Learning and Recognition.

A learning-from-demonstration controller: record what a robot sensed and what it
was told to do, learn an eigenspace of the recorded inputs, and drive by
recognising the stored situation most like the present one.
"""

from mlr._core import (
    Eigenspace,
    FormatError,
    Preprocess,
    Provenance,
    Reason,
    Recognition,
    Recognizer,
    __version__,
    num_threads,
    encode_image,
    read_image,
    set_num_threads,
    write_image,
)
from mlr._learn import learn
from mlr.incremental import update
from mlr.memory import Channel, Memory, Recording, RecordingIssue, Schema
from mlr.model import Model
from mlr.view import View
from mlr._system import cpu_info
from mlr.seed_layout import export_seed, import_seed
from mlr.collect import collect
from mlr.policy import MLRPolicy

__all__ = [
    "Channel",
    "Eigenspace",
    "FormatError",
    "MLRPolicy",
    "Memory",
    "Model",
    "Preprocess",
    "Provenance",
    "Reason",
    "Recognition",
    "Recognizer",
    "Recording",
    "RecordingIssue",
    "Schema",
    "View",
    "__version__",
    "collect",
    "cpu_info",
    "export_seed",
    "import_seed",
    "learn",
    "update",
    "num_threads",
    "encode_image",
    "read_image",
    "set_num_threads",
    "write_image",
]
