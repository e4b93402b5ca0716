"""Options of a virtual lab, validated: a bad value names the option and what is allowed."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class VirtualLabConfig(BaseModel):
    """How many robots, how lossy the IR channel is, and the OHC's and robots' timing (s)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, title="virtual lab options"
    )

    # Each robot keeps a 28 KiB flash image: 1000 robots hold 28 MB.
    robots: int = Field(30, ge=1, le=1000, description="number of virtual robots")
    ir_loss: float = Field(0.0, ge=0.0, le=1.0, description="chance each robot misses a message")
    seed: int | None = Field(0, ge=0, description="seed of the loss draws and the factory data")
    wake_interval_s: float = Field(8.0, gt=0.0, description="a sleeping robot's wake-up period")
    page_busy_s: float = Field(0.117, ge=0.0, description="interrupts off per boot page")
    ir_repeat_s: float = Field(0.01, gt=0.0, description="period of a repeated IR message")
    uids: tuple[int, ...] | None = Field(None, description="robot uids (default 1..robots)")

    @model_validator(mode="after")
    def _check_uids(self) -> VirtualLabConfig:
        if self.uids is None:
            return self
        if len(self.uids) != self.robots:
            raise ValueError(f"uids: {len(self.uids)} given for {self.robots} robots")
        if len(set(self.uids)) != len(self.uids):
            raise ValueError("uids: must be distinct")
        if not all(0 <= uid <= 0xFFFF for uid in self.uids):
            raise ValueError("uids: each must be 0..65535")
        return self

    def uid_list(self) -> list[int]:
        """The robots' uids, in order."""
        return list(self.uids) if self.uids is not None else list(range(1, self.robots + 1))
