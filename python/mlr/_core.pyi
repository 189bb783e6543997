"""Type stubs of mlr._core, the compiled core (use the mlr package instead). Written by
scripts/make_stub.py (pybind11-stubgen) from the built module: rerun it, do not edit this.
Submodules (mlr._core.sim) are typed as Any here: a stub is one file."""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Channel', 'Eigenspace', 'FormatError', 'LiveModel', 'Memory', 'Model', 'Preprocess', 'PreprocessPart', 'Provenance', 'Reason', 'Recognition', 'Recognizer', 'RecordingIssue', 'RecordingReader', 'RecordingWriter', 'Schema', 'Watch', 'active_isa', 'detected_isa', 'encode_image', 'export_seed', 'import_seed', 'is_seed_recording', 'learn', 'learn_file', 'load_images', 'num_threads', 'read_image', 'repair_recording', 'seed_keys', 'set_max_isa', 'set_num_threads', 'sim', 'summarize_episodes', 'supported_isas', 't_quantile_975', 'wilson_interval', 'write_image']
class FormatError(ValueError):
    """
    A file that is not a valid mlr (or OpenCV) file: truncated, corrupted, foreign or of an unsupported version. The message names the file and the problem.
    """
class PreprocessPart:
    """
    One channel's part of a fused transform.
    """
    def __repr__(self) -> str:
        ...
    @property
    def channel(self) -> str:
        ...
    @property
    def color(self) -> typing.Any:
        """
        An image part's colour conversion: none, gray, red_excess or key:R,G,B,TOLERANCE (None for numbers).
        """
    @property
    def crop(self) -> typing.Any:
        """
        The rectangle (top, left, height, width) of the source it reads, or None for the whole image.
        """
    @property
    def gray(self) -> bool:
        ...
    @property
    def kind(self) -> str:
        ...
    @property
    def n_features(self) -> int:
        ...
    @property
    def normalize(self) -> bool:
        """
        Whether an image part standardises each of its channels per image (image_part).
        """
    @property
    def offset(self) -> typing.Any:
        """
        One offset for the part (a float), or one per value (an array).
        """
    @property
    def output_shape(self) -> tuple:
        """
        The shape of what it gives: (height, width, channels) after colour and resize, or (n,).
        """
    @property
    def scale(self) -> typing.Any:
        """
        One scale for the part (a float), or one per value (an array).
        """
    @property
    def source_shape(self) -> tuple:
        """
        The shape of the channel it reads: (height, width, channels) or (n,).
        """
    @property
    def weight(self) -> float:
        ...
class Preprocess:
    """
    The transform from a raw observation to the feature vector an eigenspace is
    learned on. It is saved inside the model, so recognition applies exactly the
    transform that learning saw.
    
    Three kinds: ``Preprocess.vector(n)`` (no transform); ``Preprocess.image(...)``:
    an RGB or gray uint8 image of source_height x source_width x source_channels,
    optionally cropped, its colour converted (gray, red excess max(R - B, 0), or a
    colour key) and resized (area interpolation) to height x width,
    flattened row by row (uint8); and ``Preprocess.fused(parts)``: several channels
    (images and numeric ones), value k of each as (v - offset[k]) * scale[k] * weight,
    concatenated into one float32 vector, the paper's fusion of camera, IR and pose.
    ``channel`` names the channel a part reads; empty means the only channel of its
    kind (image or numeric).
    """
    __hash__: typing.ClassVar[None] = None
    @staticmethod
    def from_json(text: str) -> Preprocess:
        ...
    @staticmethod
    def fused(parts: collections.abc.Sequence[PreprocessPart]) -> Preprocess:
        """
        A fused transform of parts from image_part() and vector_part().
        """
    @staticmethod
    def image(source_height: typing.SupportsInt | typing.SupportsIndex, source_width: typing.SupportsInt | typing.SupportsIndex, source_channels: typing.SupportsInt | typing.SupportsIndex = 3, gray: bool = True, height: typing.SupportsInt | typing.SupportsIndex = 0, width: typing.SupportsInt | typing.SupportsIndex = 0, channel: str = '', crop: typing.Any = None, color: typing.Any = None) -> Preprocess:
        """
        An image transform for source_height x source_width x source_channels uint8
        images (RGB when 3 channels): a crop to the rectangle (top, left, height, width) of
        the source (None: the whole image), a colour conversion (3 channels only) and a
        resize to height x width (0 x 0 keeps the size of the crop). The conversion is
        ``color`` where given: "none", "gray", "red_excess" (max(R - B, 0) per pixel: wood
        and cardboard against gray floors) or "key:R,G,B,TOLERANCE" (255 where every channel
        is within TOLERANCE of R, G, B, else 0); otherwise gray when ``gray`` is true.
        """
    @staticmethod
    def image_part(channel: str, source_height: typing.SupportsInt | typing.SupportsIndex, source_width: typing.SupportsInt | typing.SupportsIndex, source_channels: typing.SupportsInt | typing.SupportsIndex = 3, gray: bool = True, height: typing.SupportsInt | typing.SupportsIndex = 0, width: typing.SupportsInt | typing.SupportsIndex = 0, scale: typing.SupportsFloat | typing.SupportsIndex = 0.00392156862745098, weight: typing.SupportsFloat | typing.SupportsIndex = 1.0, offset: typing.SupportsFloat | typing.SupportsIndex = 0.0, crop: typing.Any = None, color: typing.Any = None, normalize: bool = False) -> PreprocessPart:
        """
        An image channel's part of a fused transform: the crop (top, left, height, width) of the source, if given, its colour converted (color, as in image(), else gray when gray is true) and resized; pixels become (p - offset) * scale * weight (by default p / 255, in [0, 1]). normalize: each output channel is first standardised over its pixels, per image (mean 0, standard deviation 1; a flat one gives 0), which takes out a light's level and colour. A channel may have several parts.
        """
    @staticmethod
    def vector(n_features: typing.SupportsInt | typing.SupportsIndex, channel: str = '') -> Preprocess:
        """
        A plain vector of n_features values (no transform).
        """
    @staticmethod
    def vector_part(channel: str, size: typing.SupportsInt | typing.SupportsIndex, scale: typing.Any = 1.0, weight: typing.SupportsFloat | typing.SupportsIndex = 1.0, offset: typing.Any = 0.0) -> PreprocessPart:
        """
        A numeric channel's part of a fused transform: value k becomes (v - offset[k]) * scale[k] * weight; offset and scale are one number, or one per value.
        """
    def __eq__(self, arg0: Preprocess) -> bool:
        ...
    def __getstate__(self) -> str:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: str) -> None:
        ...
    def apply(self, image: numpy.ndarray) -> numpy.typing.NDArray[numpy.uint8]:
        """
        Transforms one image into its feature vector (n_features,) uint8.
        """
    def apply_sample(self, observation: typing.Any) -> numpy.ndarray:
        """
        The feature vector of one observation: a dict of channels (images uint8, numeric
        channels any numbers) or one array (the channel "observation"). uint8 for image
        transforms and vector transforms of a uint8 channel, float32 otherwise.
        """
    def to_json(self) -> str:
        ...
    @property
    def channel(self) -> str:
        """
        The channel a vector or image transform reads.
        """
    @property
    def color(self) -> typing.Any:
        """
        An image transform's colour conversion (none, gray, red_excess or key:R,G,B,TOLERANCE), else None.
        """
    @property
    def gray(self) -> bool:
        ...
    @property
    def input_shape(self) -> tuple:
        """
        The shape of a raw input: (n,) or (source_height, source_width, source_channels).
        """
    @property
    def kind(self) -> str:
        ...
    @property
    def n_features(self) -> int:
        """
        Length of the feature vector.
        """
    @property
    def output_shape(self) -> tuple:
        """
        The shape of the transformed image (height, width, channels), or (n,), before flattening.
        """
    @property
    def outputs_float(self) -> bool:
        """
        Whether it produces float32 (fused) rather than uint8 values.
        """
    @property
    def parts(self) -> list[PreprocessPart]:
        ...
class Eigenspace:
    """
    The eigenspace {mu, Lambda, nu} learned from t samples of d features (the
    paper's Learning): mean ``mean`` (d,), orthonormal ``components`` (n, d) (nu),
    and ``singular_values`` (n,) (Lambda) of the centred data matrix, decreasing.
    
    Make one with :func:`mlr.learn`; save and load it with :meth:`save` and
    :meth:`load`, exchange it with OpenCV's cv::PCA through :meth:`to_opencv` and
    :meth:`from_opencv`.
    """
    @staticmethod
    def from_opencv(path: typing.Any, n_samples: typing.SupportsInt | typing.SupportsIndex | None = None) -> Eigenspace:
        """
        Reads a cv::PCA model from an XML FileStorage file (written by cv::PCA::write
        or to_opencv). The file is checked by mlr's own strict parser; a damaged file
        raises mlr.FormatError. cv::PCA does not record how many samples it learned
        from: give n_samples for files that to_opencv did not write.
        """
    @staticmethod
    def load(path: typing.Any) -> Eigenspace:
        """
        Reads a model file. Its length and checksums are verified before anything is
        parsed: a truncated, corrupted or foreign file raises mlr.FormatError naming
        the file and the problem.
        """
    def __getstate__(self) -> bytes:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: bytes) -> None:
        ...
    def project(self, X: typing.Any) -> typing.Any:
        """
        omega = nu (x - mu): the coordinates of samples in the eigenspace.
        
        X is one sample (d,) or a batch (m, d), uint8 or float32; returns (n,) or
        (m, n) float32.
        """
    def reconstruct(self, W: numpy.ndarray) -> typing.Any:
        """
        mu + nu^T w: samples back from coordinates (n,) or (m, n); returns (d,) or (m, d) float32.
        """
    def reconstruction_error(self, X: typing.Any) -> typing.Any:
        """
        |x - mu - nu^T nu (x - mu)|: the distance of each sample from the eigenspace.
        
        X is (d,) or (m, d), uint8 or float32; returns a float or (m,) float32.
        """
    def save(self, path: typing.Any) -> None:
        """
        Writes the model file: a checksummed, versioned container, written to a
        temporary file and renamed into place, so an existing file is never left half
        written.
        """
    def to_opencv(self, path: typing.Any) -> None:
        """
        Writes the model in cv::PCA's FileStorage layout (name, vectors, values, mean)
        so that ``cv::PCA::read`` loads it; .xml, .yml or .json by extension. values are
        the covariance eigenvalues Lambda**2 / t and mean is d x 1, as cv::PCA with
        DATA_AS_COL makes them. Extra mlr_* keys let from_opencv restore the model
        exactly.
        """
    @property
    def components(self) -> numpy.ndarray:
        """
        nu, the orthonormal components (n, d) float32 (read-only); the largest entry of each is positive.
        """
    @property
    def eigenvalues(self) -> numpy.ndarray:
        """
        lambda = Lambda**2 (n,) float64.
        """
    @property
    def explained_variance_ratio(self) -> numpy.ndarray:
        """
        Each component's share of the total variance (n,) float64.
        """
    @property
    def mean(self) -> numpy.ndarray:
        """
        mu, the mean sample (d,) float32 (read-only).
        """
    @property
    def n_components(self) -> int:
        ...
    @property
    def n_features(self) -> int:
        ...
    @property
    def n_samples(self) -> int:
        ...
    @property
    def preprocess(self) -> Preprocess:
        """
        The transform that produced the learned vectors (mlr.Preprocess).
        """
    @property
    def singular_values(self) -> numpy.ndarray:
        """
        Lambda, the singular values of the centred d x t data matrix (n,) float64.
        """
    @property
    def total_variance(self) -> float:
        """
        The sum of squares of the centred data (the sum of all eigenvalues).
        """
class Provenance:
    """
    Where a stored sample came from: recording name, sample index, time stamp.
    """
    __hash__: typing.ClassVar[None] = None
    def __eq__(self, arg0: Provenance) -> bool:
        ...
    def __init__(self, recording: str, index: typing.SupportsInt | typing.SupportsIndex = -1, time_stamp: typing.SupportsFloat | typing.SupportsIndex | None = None) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def index(self) -> int:
        ...
    @property
    def recording(self) -> str:
        ...
    @property
    def time_stamp(self) -> typing.Any:
        ...
class Channel:
    """
    One named channel of a recording: numeric (any shape, a dtype of uint8, int32,
    int64, float32 or float64, a unit, optional labels of its values) or an image
    (uint8 height x width x 1 or 3, stored as PNG).
    """
    __hash__: typing.ClassVar[None] = None
    @staticmethod
    def image(name: str, height: typing.SupportsInt | typing.SupportsIndex, width: typing.SupportsInt | typing.SupportsIndex, channels: typing.SupportsInt | typing.SupportsIndex = 3) -> Channel:
        ...
    @staticmethod
    def numeric(name: str, shape: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], dtype: str = 'float32', unit: str = '', labels: collections.abc.Sequence[str] = []) -> Channel:
        ...
    def __eq__(self, arg0: Channel) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def dtype(self) -> str:
        ...
    @property
    def kind(self) -> str:
        ...
    @property
    def labels(self) -> list[str]:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def shape(self) -> tuple:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def unit(self) -> str:
        ...
class Schema:
    """
    The channels of a recording, in order.
    """
    __hash__: typing.ClassVar[None] = None
    @staticmethod
    def forklift(height: typing.SupportsInt | typing.SupportsIndex, width: typing.SupportsInt | typing.SupportsIndex, dtype: str = 'float32') -> Schema:
        """
        The paper's forklift: camera image, 8 IR distances, pose (x, y, yaw), action (velocity, angular velocity, fork position).
        """
    @staticmethod
    def from_json(text: str) -> Schema:
        ...
    def __eq__(self, arg0: Schema) -> bool:
        ...
    def __init__(self, channels: collections.abc.Sequence[Channel]) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def channel(self, name: str) -> Channel:
        ...
    def to_json(self) -> str:
        ...
    @property
    def channels(self) -> list[Channel]:
        ...
    @property
    def names(self) -> list[str]:
        ...
class RecordingIssue:
    """
    Something wrong found in a recording.
    """
    def __repr__(self) -> str:
        ...
    @property
    def bytes(self) -> int:
        ...
    @property
    def file(self) -> str:
        ...
    @property
    def kind(self) -> str:
        ...
    @property
    def message(self) -> str:
        ...
    @property
    def offset(self) -> int:
        ...
    @property
    def sample(self) -> typing.Any:
        ...
class RecordingWriter:
    def __init__(self, root: str, schema: Schema, label: str = '', rate_hz: typing.SupportsFloat | typing.SupportsIndex = 0.0, source: str = '', durability: str = 'every') -> None:
        ...
    def append(self, values: collections.abc.Sequence[numpy.ndarray], time_stamp: typing.SupportsFloat | typing.SupportsIndex = ...) -> int:
        ...
    def append_sample(self, channels: dict, time_stamp: typing.SupportsFloat | typing.SupportsIndex = ...) -> int:
        """
        Appends one sample given by channel name; the checks and conversions are RecordingWriter::append's.
        """
    def close(self) -> None:
        ...
    def flush(self) -> None:
        ...
    @property
    def is_open(self) -> bool:
        ...
    @property
    def label(self) -> str:
        ...
    @property
    def path(self) -> str:
        ...
    @property
    def schema(self) -> Schema:
        ...
    @property
    def size(self) -> int:
        ...
class RecordingReader:
    def __init__(self, path: str) -> None:
        ...
    def check(self) -> list[RecordingIssue]:
        ...
    def image(self, channel: str, i: typing.SupportsInt | typing.SupportsIndex) -> numpy.ndarray:
        ...
    def image_path(self, channel: str, i: typing.SupportsInt | typing.SupportsIndex) -> str:
        ...
    def numeric(self, channel: str) -> numpy.ndarray:
        ...
    def record_checksum(self, i: typing.SupportsInt | typing.SupportsIndex) -> int:
        ...
    @property
    def created(self) -> str:
        ...
    @property
    def indices(self) -> numpy.typing.NDArray[numpy.int64]:
        ...
    @property
    def issues(self) -> list[RecordingIssue]:
        ...
    @property
    def label(self) -> str:
        ...
    @property
    def path(self) -> str:
        ...
    @property
    def rate_hz(self) -> float:
        ...
    @property
    def schema(self) -> Schema:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def source(self) -> str:
        ...
    @property
    def time_stamps(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class Memory:
    @staticmethod
    def of(recordings: collections.abc.Sequence[str], verify_images: bool = False) -> Memory:
        """
        The given recording folders, in that order (root is empty; nothing is cached).
        """
    def __init__(self, root: str, verify_images: bool = False) -> None:
        ...
    def fill_inputs(self, preprocess: Preprocess, out: numpy.ndarray, progress: typing.Any = None, first: typing.SupportsInt | typing.SupportsIndex = -1) -> None:
        """
        Every row of inputs() into out, or with first >= 0 rows [first, first + len(out)).
        """
    def inputs_are_float(self, preprocess: Preprocess) -> bool:
        ...
    def outputs(self, channels: collections.abc.Sequence[str]) -> numpy.typing.NDArray[numpy.float32]:
        ...
    @property
    def checksum(self) -> int:
        ...
    @property
    def issues(self) -> list[RecordingIssue]:
        ...
    @property
    def provenance(self) -> list[Provenance]:
        ...
    @property
    def recordings(self) -> list[RecordingReader]:
        ...
    @property
    def root(self) -> str:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def skipped(self) -> list[str]:
        ...
class Reason:
    """
    Why recognition gave its output: a match, no agreement among the metrics (the rule chose no sample) or a novel query (the gate fired).
    
    Members:
    
      MATCH
    
      NO_AGREEMENT
    
      NOVEL
    """
    MATCH: typing.ClassVar[Reason]
    NOVEL: typing.ClassVar[Reason]
    NO_AGREEMENT: typing.ClassVar[Reason]
    __members__: typing.ClassVar[dict[str, Reason]]
    @typing.overload
    def __eq__(self, other: Reason) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: Reason) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def text(self) -> str:
        """
        "match", "no agreement" or "novel".
        """
    @property
    def value(self) -> int:
        ...
class Recognition:
    """
    The answer for one query: each metric's best stored sample (msd, smsd, mncs, smcs:
    (index, score) pairs, also in ``best``), the ``consensus`` the rule chose (None if
    it chose none), ``agreement`` (how many metrics chose it), ``novelty`` (the
    query's distance from the eigenspace over the stored samples' 99th percentile),
    ``output`` (the command recorded with the consensus, or the safe command), the
    ``reason`` (an mlr.Reason: MATCH, NO_AGREEMENT or NOVEL) and the match's ``provenance``.
    """
    def __repr__(self) -> str:
        ...
    @property
    def agreement(self) -> int:
        ...
    @property
    def best(self) -> dict:
        ...
    @property
    def consensus(self) -> typing.Any:
        ...
    @property
    def matched(self) -> bool:
        ...
    @property
    def mncs(self) -> typing.Any:
        ...
    @property
    def msd(self) -> typing.Any:
        ...
    @property
    def novelty(self) -> typing.Any:
        ...
    @property
    def output(self) -> numpy.typing.NDArray[numpy.float32]:
        ...
    @property
    def provenance(self) -> typing.Any:
        ...
    @property
    def reason(self) -> Reason:
        ...
    @property
    def smcs(self) -> typing.Any:
        ...
    @property
    def smsd(self) -> typing.Any:
        ...
class Recognizer:
    """
    A memory of stored samples — their eigenspace coordinates, the commands recorded
    with them and where they came from — and the search over it under the paper's
    four metrics: "msd" (Euclidean distance of the coordinates, minimised), "smsd"
    (distance of the Lambda-scaled coordinates, minimised), "mncs" (cosine
    similarity, maximised; 0 for a zero vector) and "smcs" (dot product of the
    Lambda-scaled coordinates, maximised). One pass over the stored samples gives
    all four; ties go to the lowest index.
    
    Recognizer(eigenspace, inputs=None, outputs=..., projections=None,
    provenance=None, *, rule="vote", novelty_threshold=3.0, safe_output=None,
    residuals=None, scan_precision="auto")
    
    Give the stored samples as raw ``inputs`` (N, d) (projected once here) or as
    ``projections`` (N, n) float32, with their ``residuals`` (N,) (the distances from
    the eigenspace that calibrate novelty; Recognizer.project gives both) if known;
    ``outputs`` (N, m) are the commands recorded
    with them. ``provenance`` is a list of Provenance or (recording, index[,
    time_stamp]) tuples. ``rule`` picks the consensus: "vote" (the index most
    metrics chose; a tie goes to the earliest metric in the order msd, smsd, mncs,
    smcs), "agree" (msd and mncs must agree, the seed author's stop rule;
    "agree:msd,smsd,mncs" names others) or one metric name. A query whose novelty
    exceeds ``novelty_threshold`` (None disables the gate) or for which the rule
    chooses nothing gets ``safe_output`` (zeros by default). ``scan_precision``
    is how the scan stores the coordinates: "float32", "float16" (2n + 12 bytes
    a sample to read instead of 4n + 12, for memories larger than the caches; the
    answers are the same, re-ranked exactly from the float coordinates) or "auto"
    (float16 once the float copy would take 64 MB).
    """
    @staticmethod
    def load(path: typing.Any, eigenspace: Eigenspace) -> Recognizer:
        """
        Reads a memory index for `eigenspace` (the model it was built with: a different
        one raises ValueError). A damaged file raises mlr.FormatError.
        """
    def __copy__(self) -> Recognizer:
        """
        A copy of the recognizer (its stored samples too), whose options can be changed apart.
        """
    def __deepcopy__(self, memo: dict) -> Recognizer:
        ...
    def __getstate__(self) -> tuple[bytes, bytes]:
        ...
    def __init__(self, eigenspace: Eigenspace, inputs: typing.Any = None, outputs: typing.Any = None, projections: typing.Any = None, provenance: typing.Any = None, *, rule: str = 'vote', novelty_threshold: typing.Any = 3.0, safe_output: typing.Any = None, residuals: typing.Any = None, scan_precision: str = 'auto') -> None:
        ...
    def __len__(self) -> int:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    def configure(self, rule: str = 'vote', novelty_threshold: typing.Any = 3.0, safe_output: typing.Any = None, scan_precision: typing.Any = None) -> None:
        """
        Sets the consensus rule, the novelty threshold and the safe command, and the scan's storage (None keeps it; a change rebuilds the scan's copy of the samples). Not while other threads query this recognizer: configure a copy (copy.copy) and hand that over instead, as MLRPolicy.swap does with models.
        """
    def predict(self, X: typing.Any, k: typing.SupportsInt | typing.SupportsIndex = 1, metric: str = 'msd', weights: str = 'uniform', temperature: typing.SupportsFloat | typing.SupportsIndex = 1.0) -> typing.Any:
        """
        k-NN commands: the average of the k best samples' outputs, with uniform weights
        or softmax weights exp(-|score - best| / (temperature * |best|)), VINN style. The
        temperature is relative to the nearest neighbour's score, so it means the same in
        any units: a neighbour (1 + temperature) times as far as the nearest weighs 1/e of
        it. weights="local_linear": locally weighted linear regression of the k best
        samples' outputs on their eigenspace coordinates (kernel max(0, 1 - d^2/d_k^2) +
        1e-3), with a ridge of `temperature` times their mean weighted squared distance on
        the slopes; the fit's value at the query is the command (it interpolates a feedback
        law rather than copying a neighbour's error). X is (d,) (returns (out_dim,)) or (m,
        d) (returns (m, out_dim)).
        """
    def project(self, X: typing.Any) -> tuple:
        """
        The coordinates and distances from the eigenspace of raw queries as recognition
        computes them (a blocked copy of the components read in one pass; it agrees with
        Eigenspace.project to about 1e-6 relative). Returns (omega, residuals).
        """
    def recognize(self, x: typing.Any) -> Recognition:
        """
        Recognises one raw input (d,) uint8 or float32; returns a Recognition.
        """
    def recognize_projected(self, omega: numpy.ndarray, residual: typing.SupportsFloat | typing.SupportsIndex | None = None) -> Recognition:
        """
        Recognises one query given by its coordinates (n,) and, optionally, its distance from the eigenspace.
        """
    def save(self, path: typing.Any) -> None:
        """
        Writes the memory index (checksummed, written atomically). The eigenspace is saved apart.
        """
    def search(self, X: typing.Any, k: typing.SupportsInt | typing.SupportsIndex = 1, metric: str = 'msd') -> tuple:
        """
        The k best stored samples for each query under one metric: X is (d,) or (m, d)
        uint8 or float32; returns (indices int64, scores float32), (m, k) or (k,), best
        first, ties to the lowest index.
        """
    def search_projected(self, W: numpy.ndarray, k: typing.SupportsInt | typing.SupportsIndex = 1, metric: str = 'msd') -> tuple:
        """
        search() for queries given by their coordinates (n,) or (m, n) float32.
        """
    @property
    def eigenspace(self) -> Eigenspace:
        ...
    @property
    def memory_bytes(self) -> int:
        """
        Bytes held for the stored samples: their float coordinates, the scan's copy, the outputs and residuals (provenance not counted).
        """
    @property
    def novelty_reference(self) -> typing.Any:
        """
        The 99th percentile of the stored residuals, the unit of novelty (None when unknown).
        """
    @property
    def novelty_threshold(self) -> typing.Any:
        ...
    @property
    def outputs(self) -> numpy.ndarray:
        """
        The stored commands (N, m) float32 (read-only).
        """
    @property
    def projections(self) -> numpy.ndarray:
        """
        The stored coordinates (N, n) float32 (read-only).
        """
    @property
    def provenance(self) -> list[Provenance]:
        ...
    @property
    def residuals(self) -> typing.Any:
        """
        The stored samples' distances from the eigenspace (None when built from projections).
        """
    @property
    def rule(self) -> str:
        ...
    @property
    def safe_output(self) -> numpy.typing.NDArray[numpy.float32]:
        """
        The command given when no match is accepted (zeros unless configured).
        """
    @property
    def scan_precision(self) -> str:
        """
        The scan's storage as asked for: "auto", "float32" or "float16".
        """
    @property
    def scan_storage(self) -> str:
        """
        The scan's storage in use: "float32" or "float16" ("auto" resolved).
        """
    @property
    def size(self) -> int:
        ...
class Watch:
    """
    What the recognised memory says other channels should read (mlr.Model.learn's
    watch=). Each stored sample keeps its values of the watched channels; judge(observation,
    match) compares the observation's with stored sample `match`'s: the largest
    |value - stored| / reference, with the reference per value the 99th percentile of the
    same discrepancy between stored samples and their matches in other recordings. Above
    the threshold for ``steps`` queries in a row, the situation is not the one recognised;
    a policy stops there, or with a finite ``clearance`` once the value furthest off also
    reads below it (in its own units: the rangers' metres).
    """
    def __init__(self, channels: collections.abc.Sequence[tuple[str, typing.SupportsInt | typing.SupportsIndex]], values: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], reference: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], threshold: typing.SupportsFloat | typing.SupportsIndex, steps: typing.SupportsInt | typing.SupportsIndex = 1, clearance: typing.SupportsFloat | typing.SupportsIndex = ...) -> None:
        ...
    def __len__(self) -> int:
        ...
    def judge(self, observation: typing.Any, match: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, str, float]:
        """
        (discrepancy, the value furthest off, e.g. 'ir[0]', what it reads now) of an observation's watched channels against stored sample `match`.
        """
    @property
    def channels(self) -> list[tuple[str, int]]:
        """
        The watched channels: (name, number of values).
        """
    @property
    def clearance(self) -> float:
        """
        Below what reading the value furthest off makes a policy in alarm stop (inf: wherever).
        """
    @property
    def reference(self) -> numpy.typing.NDArray[numpy.float32]:
        """
        Per value, the discrepancy the memory itself reaches (its 99th percentile), (K,).
        """
    @property
    def steps(self) -> int:
        """
        How many queries in a row above the threshold make a policy stop.
        """
    @property
    def threshold(self) -> float:
        ...
    @property
    def values(self) -> numpy.typing.NDArray[numpy.float32]:
        """
        The stored samples' watched values, (N, K).
        """
class Model:
    """
    The compiled half of mlr.Model: a recognizer (which holds its eigenspace) and the
    card, a JSON object saying where the model came from. Use mlr.Model.
    """
    @staticmethod
    def file_kind(path: typing.Any) -> str:
        """
        What an mlr file holds: 'model', 'eigenspace' or 'memory index' (mlr.FormatError otherwise).
        """
    @staticmethod
    def load(path: typing.Any) -> Model:
        """
        Reads a model file; a model saved as three files (model.mlr, model.idx beside it,
        model.json) loads too. A damaged or incomplete file raises mlr.FormatError.
        """
    def __getstate__(self) -> bytes:
        ...
    def __init__(self, recognizer: Recognizer, card: str = '{}') -> None:
        ...
    def __setstate__(self, arg0: bytes) -> None:
        ...
    def save(self, path: typing.Any) -> None:
        """
        Writes the model file (checksummed, written atomically).
        """
    def set_watch(self, watch: Watch) -> None:
        """
        Sets the watch (one value column per stored sample), or removes it (None).
        """
    @property
    def card(self) -> str:
        """
        The card: a JSON object, as text.
        """
    @property
    def eigenspace(self) -> Eigenspace:
        ...
    @property
    def recognizer(self) -> Recognizer:
        ...
    @property
    def watch(self) -> Watch:
        """
        The watch over other channels (mlr._core.Watch), or None.
        """
class LiveModel:
    """
    The model a controller recognises with now, swapped for a newly learned one while
    queries go on from other threads. Every recognize() takes the current model once and
    answers wholly from it (preprocessing, eigenspace, memory index, watch); a swap takes
    effect for the queries that start after it, and the model a query took lives until it
    ends. swap() refuses a model that reads other inputs (channels, shapes, sizes) than
    the current one. Models in use are shared as they are: change one by swapping in a
    changed copy, never in place (Recognizer.configure is not safe beside queries).
    """
    @staticmethod
    def reads(model: Model) -> str:
        """
        What a model reads: its channels with their source shapes or sizes, e.g. 'camera 120x160x3, ir 5'.
        """
    def __init__(self, model: Model) -> None:
        ...
    def recognize(self, observation: typing.Any) -> tuple[Recognition, typing.Any, int]:
        """
        Recognises one observation (a dict of channels, or one array for a model that reads one
        channel) with the current model: (Recognition, the watch's (discrepancy, value,
        reading) on the match or None, the generation of the model that answered).
        """
    def swap(self, model: Model) -> int:
        """
        Makes `model` the current one; returns its generation.
        """
    @property
    def generation(self) -> int:
        """
        How many swaps led to the current model.
        """
    @property
    def model(self) -> Model:
        """
        The current model (mlr._core.Model).
        """
def _eigenspace_from_gram(mean: typing.Any, components: typing.Any, values: typing.Any, trace: typing.SupportsFloat | typing.SupportsIndex, t: typing.SupportsInt | typing.SupportsIndex, exact_gram: bool, n_components: typing.SupportsInt | typing.SupportsIndex = 0, retained_variance: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_components: typing.SupportsInt | typing.SupportsIndex = 0, preprocess: Preprocess = None) -> Eigenspace:
    """
    The eigenspace from _gram_eigenpairs' values and the components (d, k): the centred data times each vector where t <= d, else the vectors (mlr.distributed).
    """
def _gram_eigenpairs(gram: typing.Any, trace: typing.SupportsFloat | typing.SupportsIndex, t: typing.SupportsInt | typing.SupportsIndex, d: typing.SupportsInt | typing.SupportsIndex, n_components: typing.SupportsInt | typing.SupportsIndex = 0, retained_variance: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_components: typing.SupportsInt | typing.SupportsIndex = 0, seed: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
    """
    The top eigenpairs (values, vectors (m, k)) of a centred Gram, by learn()'s rule (mlr.distributed).
    """
def _gram_products_eigenpairs(apply: typing.Any, trace: typing.SupportsFloat | typing.SupportsIndex, t: typing.SupportsInt | typing.SupportsIndex, d: typing.SupportsInt | typing.SupportsIndex, n_components: typing.SupportsInt | typing.SupportsIndex = 0, retained_variance: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_components: typing.SupportsInt | typing.SupportsIndex = 0, oversampling: typing.SupportsInt | typing.SupportsIndex = 4, power_iterations: typing.SupportsInt | typing.SupportsIndex = -1, tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-06, seed: typing.SupportsInt | typing.SupportsIndex = 0, progress: typing.Any = None, perturbation: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], dict]:
    """
    The top eigenpairs (values, vectors (m, k), report) of the centred Gram A of the smaller side, by the randomized method over products computed elsewhere: apply(u) returns A u (m, l) for a block u (m, l) in float64, from data within `perturbation` (spectral norm) of the exact A (mlr.distributed).
    """
def active_isa() -> str:
    """
    The kernel level in use now (detected, capped by set_max_isa).
    """
def detected_isa() -> str:
    """
    The fastest kernel level this CPU supports: 'scalar', 'avx2', 'avx512' or 'amx'.
    """
def encode_image(image: numpy.ndarray, format: str = 'jpeg', quality: typing.SupportsInt | typing.SupportsIndex = 80) -> bytes:
    """
    Encodes a gray or RGB uint8 image as JPEG (quality 1 to 100) or PNG bytes, for display.
    """
def export_seed(recording: str, dest: str, progress: typing.Any = None) -> str:
    ...
def import_seed(folder: str, root: str, skip_bad: bool = False, dtype: str = 'float64', rate_hz: typing.SupportsFloat | typing.SupportsIndex = 1.0, label: str = '', progress: typing.Any = None) -> dict:
    ...
def is_seed_recording(folder: str) -> bool:
    """
    Whether folder holds seed-layout sample files (data_<digits>.xml).
    """
def learn(X: typing.Any, n_components: typing.SupportsInt | typing.SupportsIndex = 0, retained_variance: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_components: typing.SupportsInt | typing.SupportsIndex = 0, method: str = 'auto', oversampling: typing.SupportsInt | typing.SupportsIndex = 4, power_iterations: typing.SupportsInt | typing.SupportsIndex = -1, tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-06, seed: typing.SupportsInt | typing.SupportsIndex = 0, preprocess: Preprocess = None, progress: typing.Any = None, report: bool = False, memory_limit: typing.SupportsInt | typing.SupportsIndex = 0) -> typing.Any:
    ...
def learn_file(path: str, offset: typing.SupportsInt | typing.SupportsIndex, t: typing.SupportsInt | typing.SupportsIndex, d: typing.SupportsInt | typing.SupportsIndex, n_components: typing.SupportsInt | typing.SupportsIndex = 0, retained_variance: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_components: typing.SupportsInt | typing.SupportsIndex = 0, method: str = 'auto', oversampling: typing.SupportsInt | typing.SupportsIndex = 4, power_iterations: typing.SupportsInt | typing.SupportsIndex = -1, tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-06, seed: typing.SupportsInt | typing.SupportsIndex = 0, preprocess: Preprocess = None, progress: typing.Any = None, report: bool = False, memory_limit: typing.SupportsInt | typing.SupportsIndex = 0) -> typing.Any:
    """
    Out of core: t uint8 samples of d bytes, row after row from byte `offset` of the file at `path`, read a chunk at a time within memory_limit bytes (mlr.learn calls this for a memory-mapped X with memory_limit).
    """
def load_images(paths: collections.abc.Sequence[str], preprocess: Preprocess, progress: typing.Any = None) -> numpy.typing.NDArray[numpy.uint8]:
    ...
def num_threads() -> int:
    """
    Threads mlr's heavy work runs on.
    """
def read_image(path: typing.Any) -> numpy.typing.NDArray[numpy.uint8]:
    """
    Reads an 8-bit image file as (height, width) gray or (height, width, 3) RGB uint8.
    """
def repair_recording(path: str) -> list[RecordingIssue]:
    ...
def seed_keys() -> list[str]:
    """
    The keys of a seed-layout sample file, in the seed's order.
    """
def set_max_isa(name: str) -> None:
    """
    Caps the kernel level (for tests and benchmarks).
    """
def set_num_threads(n: typing.SupportsInt | typing.SupportsIndex) -> None:
    """
    Sets the threads mlr's heavy work runs on; 0 restores the default (all cores, or MLR_NUM_THREADS).
    """
def summarize_episodes(episodes: list) -> dict:
    """
    The statistics of a run of episodes, as mlr-recognize --sim reports them: each
    episode a dict with steps, time, return, gate_fires (steps given the safe action),
    latencies_ms (each step's; without them the latency quantiles are None) and, where reported, success, collision (True, False or
    None) and mean_route_distance. Returns episodes, successes, success_rate,
    success_ci95 (95% Wilson), return_mean, return_sd, return_ci95 (95% t-interval),
    collisions, mean_route_distance, mean_time, steps, gate_fire_rate and
    latency_ms_p50/_p99 over all steps; None where there is nothing to count.
    """
def supported_isas() -> list[str]:
    """
    Every kernel level this machine can run, slowest first.
    """
def t_quantile_975(df: typing.SupportsInt | typing.SupportsIndex) -> float:
    """
    Student's t 97.5% quantile (a table to 30 degrees of freedom, then Cornish-Fisher).
    """
def wilson_interval(successes: typing.SupportsInt | typing.SupportsIndex, n: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, float]:
    """
    The 95% Wilson score interval (low, high) of a success rate.
    """
def write_image(path: typing.Any, image: numpy.ndarray) -> None:
    """
    Writes a gray or RGB uint8 image; the format follows the extension.
    """
__version__: str = '0.1.0'
sim: typing.Any
