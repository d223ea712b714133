"""An emulated serial device on a pseudo-terminal: what the host's driver opens as its port (the
pty's slave side) and a daemon thread that serves the master side until `stop()`."""

from __future__ import annotations

import os
import threading
import tty
from abc import ABC, abstractmethod
from typing import Self


class PtyDevice(ABC):
    """A raw pseudo-terminal served by `_serve` in a daemon thread; `port` is the path for the host."""

    def __init__(self, thread_name: str):
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._master_open = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=thread_name, daemon=True)

    def start(self) -> Self:
        """Start serving the pty (in a daemon thread)."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self._close_master()
        os.close(self._slave)

    def _close_master(self) -> None:
        if self._master_open:
            self._master_open = False
            os.close(self._master)

    @abstractmethod
    def _serve(self) -> None:
        """Answer the host on the pty's master side until `_stop` is set."""
