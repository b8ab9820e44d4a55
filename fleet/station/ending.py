"""The end of a mission: every vehicle to the end mode, retried until each is confirmed in it.

A vehicle is confirmed once it acknowledges the mode command or its heartbeat reports the mode.
Until then the command is sent again (each send with the link's own retries), for as long as the
vehicle is heard; one that is lost is waited for END_GRACE s of vehicle time in case it comes
back. After an interruption (Ctrl-C) the station is impatient: INTERRUPTED_LIMIT s in all. The
vehicles left unconfirmed are named in the summary.
"""

from __future__ import annotations

from fleet.link.protocol import PlaneMode
from fleet.records import EventKind

END_LIMIT = 30.0  # s of vehicle time the end may take at the most
INTERRUPTED_LIMIT = 3.0  # ... after an interruption
RESEND_AFTER = 1.0  # s of vehicle time between sends of the end mode to a silent vehicle


def end_mission(st, patient: bool = True) -> dict[int, str]:
    """Switch every vehicle `st` (a Station) has heard to its end mode; returns the ones not
    confirmed in it, each with why ("lost", "refused", "no answer")."""
    mode = PlaneMode[st.config.end_mode]
    link, clock = st.link, st.link.clock
    st.ending = True  # no admission goes on from here
    start = clock.now()
    limit = start + (min(END_LIMIT, st.config.end_grace + 10.0) if patient else
                     INTERRUPTED_LIMIT)
    todo = sorted(i for i in st.vehicles if i in link.states)
    handles, next_send, confirmed, refused = {}, dict.fromkeys(todo, start), set(), set()
    while True:
        now = clock.now()
        for i in todo:
            h = handles.get(i)
            if (h is not None and h.ok) or link.states[i].custom_mode == mode:
                confirmed.add(i)
            elif h is not None and h.done:
                if h.result is not None:
                    refused.add(i)
                handles.pop(i)
                next_send[i] = now + RESEND_AFTER
        pending = [i for i in todo if i not in confirmed]
        waiting = [i for i in pending
                   if link.states[i].alive or now - start < st.config.end_grace]
        if not waiting or now >= limit:
            break
        for i in pending:
            if link.states[i].alive and i not in handles and now >= next_send[i]:
                handles[i] = st.action.set_mode(i, mode, wait=False)
        st.poll(0.02)
    unconfirmed = {i: "lost" if not link.states[i].alive else
                   "refused" if i in refused else "no answer" for i in pending}
    text = f"mission over: vehicles to {mode.name}"
    if unconfirmed:
        text += "; not confirmed: " + ", ".join(f"v{i} ({why})" for i, why in unconfirmed.items())
    st.note(EventKind.END, "warn" if unconfirmed else "info", text)
    return unconfirmed
