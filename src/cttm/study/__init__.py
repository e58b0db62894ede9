"""The observer study: the paper's human benchmark run on any dataset, scored like a method.

Observers watch clips of recorded events, each stopped at a pause point τ, and say
whether the person keeps or gives the turn (§V: the button-press study on paused videos).

- `cttm.study.plan`: draw the clips (balanced by class, τ and subject) and assign them to
  participants so that nobody judges their own recordings; written with its seed.
- `cttm.study.stimulus`: what a clip shows (a video, a moving figure, the channels drawn
  as they unfold), only up to its pause point.
- `cttm.study.store`: the answers in SQLite, one committed row per answer.
- `cttm.study.web`: the local web page (Starlette, imported only there).
- `cttm.study.score`: the human row: the methods' metrics with a participant × subject
  bootstrap, Fleiss' κ and response times.

See docs/study.md.
"""

__all__: list[str] = []
