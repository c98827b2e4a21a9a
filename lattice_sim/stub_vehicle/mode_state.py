"""The autopilot's mode: its name in the flavour's words, and the behaviour it follows.

Mostly the behaviour is the mode's (:attr:`~.flavours.AutopilotFlavour.modes`); the
exception is a take-off inside another mode (ArduCopter's GUIDED climbs, then
hovers). A switch *changes the mode*, and deserves a STATUSTEXT, when the behaviour or
the mode changes, a variant (BRAKE) counting as the mode it is a variant of (LOITER).
"""

from __future__ import annotations

from lattice_sim.stub_vehicle.flavours import AutopilotFlavour, Behaviour

__all__ = ["ModeState"]


class ModeState:
    """Mode and behaviour of one autopilot, starting in the flavour's initial mode.

    Parameters
    ----------
    flavour : AutopilotFlavour
    """

    def __init__(self, flavour: AutopilotFlavour) -> None:
        self.flavour = flavour
        self.mode = flavour.initial_mode
        self.behaviour = flavour.modes[self.mode]

    def switch(self, behaviour: Behaviour, mode: str | None = None) -> bool:
        """Follow ``behaviour`` in ``mode``; True when that changes the mode.

        Parameters
        ----------
        behaviour : Behaviour
        mode : str, optional
            The mode a client asked for. None: the autopilot's own choice, the
            flavour's mode for ``behaviour``, in which a variant of that mode stays
            as it is (a failsafe hold leaves BRAKE shown as BRAKE).
        """
        fl = self.flavour
        if mode is None:
            mode = fl.mode_for[behaviour]
            if fl.canonical(self.mode) == mode:
                mode = self.mode
        changed = (fl.canonical(mode), behaviour) != (fl.canonical(self.mode), self.behaviour)
        self.mode, self.behaviour = mode, behaviour
        return changed

    def setpoint_ends_takeoff(self) -> bool:
        """A take-off inside a GUIDED mode gives way to a client's setpoint (as Copter's
        does); True when it did."""
        if self.behaviour is Behaviour.TAKEOFF and self.flavour.modes[self.mode] is (
            Behaviour.GUIDED
        ):
            self.behaviour = Behaviour.GUIDED
            return True
        return False
