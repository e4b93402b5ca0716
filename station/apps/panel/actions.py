"""What a panel tab may ask for: one pydantic model per action, checked before anything is sent.

A tab sends JSON such as ``{"action": "command", "name": "run", "duration_s": 3}``;
``parse_action`` returns the model or raises an ``ActionError`` naming the field that is
wrong, which the panel shows in its log. Limits mirror the CLI's (``kilostation ohc``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from ohc_protocol.calib import MOTOR_SAFE_MAX, UID_MAX
from ohc_protocol.errors import PortRefusedError
from ohc_protocol.ports import check_port_name
from ohc_protocol.strict import StrictModel
from station.errors import StationError

MAX_BROADCAST_S = 3600.0
DEFAULT_BROADCAST_S = 3.0
DEFAULT_MATCH_RUNS = 50  # as trial match's --runs
MAX_MATCH_RUNS = 1000
MAX_HEX_TEXT = 200_000  # characters: an Intel-HEX file of the largest program is ~78,000


class ActionError(StationError):
    """An action a tab sent that cannot be done as asked (the message says which field)."""


class _Action(StrictModel):
    """The base of every action a tab sends (unknown fields and non-finite numbers refused)."""


class _Timed(_Action):
    """A broadcast: repeated for ``duration_s`` lab seconds then STOP, or until Stop (``keep``)."""

    duration_s: float = Field(DEFAULT_BROADCAST_S, ge=0, le=MAX_BROADCAST_S)
    keep: bool = False


class Command(_Timed):
    """Broadcast a robot command (kilogui's buttons) or BOOT."""

    action: Literal["command"]
    name: Literal["bootload", "run", "pause", "sleep", "wakeup", "voltage", "reset", "charge"]


class Stop(_Action):
    """End whatever is going on: the broadcast, an upload, a trial."""

    action: Literal["stop"]


class LedToggle(_Action):
    """Toggle the OHC's own LED."""

    action: Literal["led"]


class UserMessage(_Timed):
    """A user message: type 0..127 and up to 9 data bytes in hex, repeated or sent once."""

    action: Literal["message"]
    type: int = Field(0, ge=0, le=127)
    data: str = ""
    single: bool = False

    @field_validator("data")
    @classmethod
    def _hex_bytes(cls, text: str) -> str:
        try:
            data = bytes.fromhex(text.replace(":", " "))
        except ValueError:
            raise ValueError(f"{text!r} is not hex bytes (e.g. 01ff)") from None
        if len(data) > 9:
            raise ValueError(f"a message carries at most 9 data bytes, got {len(data)}")
        return data.hex()

    @property
    def payload(self) -> bytes:
        return bytes.fromhex(self.data)


class Upload(_Action):
    """Upload a registered program (``program``) or an Intel-HEX file's text (``hex_text``)."""

    action: Literal["upload"]
    program: str | None = Field(None, min_length=1)
    hex_name: str = Field("upload.hex", min_length=1, max_length=200)
    hex_text: str | None = Field(None, max_length=MAX_HEX_TEXT)
    passes: int = Field(3, ge=1, le=100_000)

    @model_validator(mode="after")
    def _one_source(self) -> Upload:
        if (self.program is None) == (self.hex_text is None):
            raise ValueError("give a registered program or an Intel-HEX file, one of the two")
        return self


class Calibrate(_Timed):
    """A CALIB message of the calibration dialog: a test mode, the uid, or SAVE."""

    action: Literal["calib"]
    mode: Literal["uid", "left", "right", "straight", "save"]
    uid: int = Field(0, ge=0, le=UID_MAX)
    turn_left: int = Field(0, ge=0, le=255)
    turn_right: int = Field(0, ge=0, le=255)
    straight_left: int = Field(0, ge=0, le=255)
    straight_right: int = Field(0, ge=0, le=255)
    force: bool = False

    @model_validator(mode="after")
    def _safe_motors(self) -> Calibrate:
        used = {
            "left": ("turn_left",),
            "right": ("turn_right",),
            "straight": ("straight_left", "straight_right"),
        }.get(self.mode, ())
        fast = [name for name in used if getattr(self, name) > MOTOR_SAFE_MAX]
        if fast and not self.force:
            raise ValueError(
                f"{fast[0]} {getattr(self, fast[0])} is above {MOTOR_SAFE_MAX}: kilolib warns "
                "that high motor values held for long damage the motors"
            )
        return self


class CalibrationDialog(_Action):
    """The calibration dialog opened or closed (closing it sends WAKEUP, as kilogui does)."""

    action: Literal["calib_dialog"]
    open: bool
    duration_s: float = Field(DEFAULT_BROADCAST_S, ge=0, le=MAX_BROADCAST_S)


class Connect(_Action):
    """Open the backend again on another serial port."""

    action: Literal["connect"]
    port: str = Field(min_length=1, max_length=500)

    @field_validator("port")
    @classmethod
    def _openable(cls, port: str) -> str:
        """Refused here, before the backend in use is closed: only ports a lab needs."""
        try:
            return check_port_name(port)
        except PortRefusedError as error:
            raise ValueError(str(error)) from None


class Ports(_Action):
    """List the serial ports again."""

    action: Literal["ports"]


class TrialStart(_Action):
    """Run a trial from a spec file on this machine; ``matched``: then simulate it ``runs``
    times from the real start and compare (``kilostation trial match``)."""

    action: Literal["trial_start"]
    spec: str = Field(min_length=1, max_length=1000)
    matched: bool = False
    runs: int = Field(DEFAULT_MATCH_RUNS, ge=2, le=MAX_MATCH_RUNS)


Action = Annotated[
    Command
    | Stop
    | LedToggle
    | UserMessage
    | Upload
    | Calibrate
    | CalibrationDialog
    | Connect
    | Ports
    | TrialStart,
    Field(discriminator="action"),
]
_ACTIONS: TypeAdapter[Action] = TypeAdapter(Action)


def parse_action(data: Any) -> Action:
    """The action in ``data`` (a decoded JSON object); an ActionError names what is wrong."""
    from ohc_protocol.files import describe_problems

    try:
        return _ACTIONS.validate_python(data)
    except ValidationError as error:
        raise ActionError(f"refused: {describe_problems(error)}") from None
