"""Words for people: the labels, units and one-line tips the editor shows for every concept.

The code's names (``w_b``, ``english_dub``, ``closure_hit_rate_untouched``)
stay in the code and the docs; the window shows these. A metric carries its
aim, so the Metrics panel can colour it pass or attention.
"""

from __future__ import annotations

from dataclasses import dataclass

from vdub_studio.core.events import EventKind, EventSource, EventStatus

#: A closure longer than this (s) is said in the status bar (a bilabial spans 60-200 ms in speech).
LONG_CLOSURE_S = 0.3


def long_closure_note(kind: EventKind, start: float, end: float) -> str:
    """A warning for a closure stretched past :data:`LONG_CLOSURE_S` ("" otherwise): allowed, but said."""
    if kind is not EventKind.BILABIAL or end - start <= LONG_CLOSURE_S:
        return ""
    return (f"this closure lasts {(end - start) * 1000:.0f} ms: lips rarely stay closed over "
            f"{LONG_CLOSURE_S * 1000:.0f} ms (across a vowel?); check it or split it (S)")


KIND_LABELS = {EventKind.BILABIAL: "closure (p b m)", EventKind.LABIODENTAL: "lip to teeth (f v)",
               EventKind.ROUNDING: "rounding (oo w)", EventKind.MIX: "keep original (mix)"}
SOURCE_LABELS = {EventSource.ALIGNMENT: "script", EventSource.RECOGNITION: "recognised speech",
                 EventSource.VISUAL: "dubber's lips", EventSource.MANUAL: "by hand",
                 EventSource.IMPORTED: "TextGrid"}
STATUS_LABELS = {EventStatus.AUTOMATIC: "automatic", EventStatus.EDITED: "edited", EventStatus.VERIFIED: "verified"}
#: The timeline's status legend (the same drawing rules as ``timeline.items.STATUS_PENS``): coloured
#: swatches, the words in the palette's text colour (legible on a light or a dark theme).
STATUS_LEGEND_HTML = ("<b style='color:#8a8a8a'>&#9639;</b> automatic (hatched, dashed) &nbsp; "
                      "<b style='color:#d9a400'>&#9632;</b> edited (solid, yellow edge) &nbsp; "
                      "<b style='color:#2aa84a'>&#10003;</b> verified (solid, thick green edge) &nbsp; "
                      "<b style='color:#3c6ec8'>&#9633;</b> selected (white frame)")


@dataclass(frozen=True)
class Param:
    """How the Inspector shows one method parameter."""

    label: str
    unit: str
    tip: str
    choices: dict[str, str] | None = None   #: value -> label, for a drop-down


PARAMS: dict[str, Param] = {
    "w_b": Param("Match the dubber's mouth shape", "weight",
                 "How strongly each retrieved mouth frame must look like the dubber's mouth shape"),
    "w_m": Param("Match the dubber's mouth motion", "weight",
                 "How strongly the retrieved frames must move like the dubber's mouth from frame to frame"),
    "w_f": Param("Avoid jumps between frames", "weight",
                 "Penalty for jumping between distant actor frames; higher is smoother but follows the dub less"),
    "expressiveness": Param("Mouth motion strength", "x",
                            "Scales the transferred mouth motion: 1 as the dubber moves, below 1 calmer"),
    "match_distribution": Param("Fit the dubber to the actor's range", "",
                                "Map each of the dubber's mouth movements onto the range the actor shows"),
    "extrapolation": Param("Limit beyond the actor's range", "x range",
                           "Mouth shapes are softly limited to this multiple of what the actor shows (0: no limit)"),
    "closure_window": Param("Closure ramp", "frames",
                            "Frames over which the lips ease into and out of each closure"),
    "detail_window": Param("Detail smoothing", "frames", "Frames over which fine mouth detail is smoothed"),
    "feather_radius": Param("Blend edge softness", "px", "Width of the soft edge where the new mouth meets the shot"),
    "dubber_offset_s": Param("Dubber delay", "s",
                             "Where the dubber clip starts in the shot; auto: its place in the dub stem, "
                             "or 0 without one"),
    "length_policy": Param("Unequal lengths", "", "What to do when the dub is longer or shorter than the shot",
                           {"pad_actor": "hold the actor's last frame", "hold": "hold the dubber's last frame",
                            "trim": "cut to the shorter"}),
    "interior_mode": Param("Mouth interior", "", "Teeth and tongue from the actor's own frames, or built teeth",
                           {"retrieved": "actor's own frames", "proxies": "built teeth (proxies)"}),
    "interpolation": Param("New mouth amount", "0-1", "Mix of the new mouth (1) and the original (0) everywhere"),
    "seam_color_match": Param("Colour match at the edge", "", "How the new mouth's colour is matched to the shot",
                              {"none": "none", "mean_std": "match brightness and contrast",
                               "poisson": "seamless blend (slower)"}),
    "english_dub": Param("The dub is in English", "",
                         "Lets the script's forced alignment place the closures (more precise than recognition)"),
    "motion_source": Param("Mouth moved by", "",
                           "The dubber's video, or the dub audio alone (built from the actor's own frames; "
                           "always so without a dubber video)",
                           {"video": "the dubber's video", "audio": "the dub audio alone"}),
}


@dataclass(frozen=True)
class Metric:
    """How the Metrics panel shows one quality figure: words, unit, aim and how to judge it."""

    label: str
    unit: str
    tip: str
    aim: str = ""                              #: the aim in words ("at least 0.8"); "" for a plain fact
    passes: object = None                      #: value -> bool, or None for a plain fact


def _at_least(x: float):
    return lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v >= x


def _at_most(x: float):
    return lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v <= x


_COMPARE = "For comparison: the same figure for the untouched shot"
METRICS: dict[str, Metric] = {
    "closure_hit_rate": Metric("Closures that close", "share",
                               "Share of the closures (p b m) where the lips of the result really meet",
                               "at least 0.90", _at_least(0.9)),
    "closure_hit_rate_untouched": Metric("Closures that close, untouched shot", "share", _COMPARE),
    "open_corr": Metric("Mouth opening follows the dubber", "correlation",
                        "How closely the result's mouth opening follows the dubber's (1: exactly)",
                        "at least 0.80", _at_least(0.8)),
    "open_corr_untouched": Metric("Mouth opening follows the dubber, untouched shot", "correlation", _COMPARE),
    "open_corr_loudness": Metric("Mouth opening follows the dub's loudness", "correlation",
                                 "Audio-driven: no dubber video to follow, so the opening is compared with how "
                                 "loud the dub is (1: exactly; a mouth also opens in quiet vowels)"),
    "open_corr_loudness_untouched": Metric("Mouth opening follows the dub's loudness, untouched shot",
                                           "correlation", _COMPARE),
    "motion_source": Metric("Mouth moved by", "", "video: the dubber's tracked mouth; audio: the dub stem alone"),
    "silence_motion": Metric("Mouth motion in silences", "per frame",
                             "How much the mouth moves where the dub is silent (lower is stiller)",
                             "at most 0.02", _at_most(0.02)),
    "silence_motion_untouched": Metric("Mouth motion in silences, untouched shot", "per frame", _COMPARE),
    "changed_region_psnr": Metric("Likeness inside the changed area", "dB",
                                  "How close the changed area stays to the original picture (higher is closer)"),
    "outside_mask_identical": Metric("Picture untouched outside the mouth", "",
                                     "Every pixel outside the changed mouth area is exactly the original",
                                     "yes", lambda v: v is True),
    "region_below_eyes": Metric("Changes stay below the eyes", "", "No change reaches the eyes",
                                "yes", lambda v: v is True),
    "retracked_valid_fraction": Metric("Face found in the result", "share of frames",
                                       "Share of the result's frames where the face tracker still finds the face",
                                       "at least 0.95", _at_least(0.95)),
    "flicker_ratio": Metric("Mouth flicker against the original", "x",
                            "How much more the mouth area changes frame to frame than in the original (1: same)",
                            "at most 1.5", _at_most(1.5)),
    "bilabial_events": Metric("Closures in the dub", "events", "Closures (p b m) the result must show"),
    "silences": Metric("Silences in the dub", "", "Pauses of 300 ms or more in the dub"),
    "changed_frames": Metric("Frames changed", "frames", "Frames where the mouth was replaced"),
    "frames": Metric("Frames in the shot", "frames", "Frames of the shot"),
    "self_reenactment_psnr": Metric("Self-reenactment likeness", "dB",
                                    "The actor driven by their own performance, against the original",
                                    "at least 30 dB", _at_least(30.0)),
    "dubber_offset_s": Metric("Dubber delay", "s", "Where the dubber clip starts against the shot"),
}


def metric_for(name: str) -> Metric:
    """The words for a figure; an unknown one is shown by its name in plain spaces, without an aim."""
    return METRICS.get(name) or Metric(name.replace("_", " ").capitalize(), "", name)
