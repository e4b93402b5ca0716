"""Root error of the OHC protocol package, with subclasses by phase."""


class OHCError(Exception):
    """Anything that went wrong talking to an overhead controller or building its packets."""


class PacketError(OHCError, ValueError):
    """A packet or message that cannot be built or parsed (bad field value, length, checksum)."""


class ProgramError(OHCError):
    """An Intel-HEX program the robots cannot take, or a malformed file (names file and line)."""


class PortNotFoundError(OHCError):
    """No OHC port was named and none (or more than one) was found by its FTDI VID:PID."""


class LinkOpenError(OHCError):
    """The OHC's serial port could not be opened."""


class PortRefusedError(LinkOpenError):
    """A port name that is not a device path nor a URL a lab needs (``spy://`` writes files)."""


class LinkLostError(OHCError):
    """The OHC's serial port failed while in use (unplugged, closed by the other side)."""


class UploadTimeError(OHCError, ValueError):
    """An upload time limit too short for one pass of the program, refused before sending."""


class UploadInterruptedError(LinkLostError):
    """The link failed during an upload; carries how far the upload got."""

    def __init__(self, message: str, *, passes_completed: int, packets_sent: int) -> None:
        super().__init__(message)
        self.passes_completed = passes_completed
        self.packets_sent = packets_sent
