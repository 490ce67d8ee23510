"""This tick's feedback slots: which feedback frame counts for the tick the loop is in (pure).

The loop parses every frame it receives; a feedback frame (encoders, joint position) is then
offered to :class:`FeedbackSlots`, which decides from the tick, the SYNC counter and what the tick
already has whether the frame is the tick's sample, a stale one (another tick's counter, or, for
profiles without a counter, the frame a missed tick was owed) or a duplicate. No bus, no clock:
the decision is the same in lockstep, in real time and in replay.
"""

from __future__ import annotations

from canrig.dbc.message_codec import Value

__all__ = ["FeedbackSlots"]


class FeedbackSlots:
    """The feedback of one tick, node by node.

    :param node_ids: the drive nodes whose feedback a tick needs.
    :param counted: whether the feedback frames carry the SYNC counter (else a tick that completes
        without a node's frame leaves that frame *owed*: the next one to arrive is stale).
    """

    def __init__(self, node_ids: tuple[int, ...], *, counted: bool) -> None:
        self.node_ids = node_ids
        self.counted = counted
        #: node -> the decoded values of this tick's feedback frame
        self.feedback: dict[int, tuple[Value, ...]] = {}
        #: node -> feedback frames still owed to ticks that completed without them (no counter)
        self.owed: dict[int, int] = {}
        #: the tick the slots belong to (``None``: between ticks, before tick 0, in the safe stop)
        self.tick: int | None = None
        #: the SYNC counter this tick's feedback must carry
        self.expect_counter = 0
        #: this tick's feedback went into the application already
        self.consumed = False
        self._nodes = len(node_ids)

    def begin(self, k: int, counter: int) -> None:
        """Tick *k* starts: its SYNC carries *counter*; the slots are empty."""
        self.tick = k
        self.expect_counter = counter
        self.feedback.clear()
        self.consumed = False

    def offer(self, node: int, values: tuple[Value, ...], counter: int | None) -> str | None:
        """A feedback frame of *node* arrived.

        :returns: ``None`` when it is this tick's sample (kept), else why it is rejected:
            ``"stale"`` (between ticks, another tick's counter, or owed to a missed tick) or
            ``"duplicate"`` (the tick has this node's frame already, or was decided).
        """
        if self.tick is None or (counter is not None and counter != self.expect_counter):
            return "stale"
        if counter is None and self.owed.get(node):  # no counter: the frame a missed tick was owed
            self.owed[node] -= 1
            return "stale"
        if node in self.feedback or self.consumed:
            return "duplicate"
        self.feedback[node] = values
        return None

    def complete(self) -> bool:
        """Every node's frame is in."""
        return len(self.feedback) == self._nodes

    def missed(self) -> None:
        """The tick completed without some node's frame: without a counter, that frame is owed."""
        if self.counted:
            return
        for n in self.node_ids:
            if n not in self.feedback:
                self.owed[n] = self.owed.get(n, 0) + 1
