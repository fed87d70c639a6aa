"""The server of section 5.1 that runs on the robot's computer: it relays posture messages from a
TCP client (the user interface) to the real-time module's serial link, and the module's data
logs and status back. Frames are checked and re-framed per hop, so each link counts its own
losses, and the serial port is reopened by itself if it drops.
"""

from __future__ import annotations

import select
import socket
import threading
import time

import serial

from .framing import FrameEncoder
from .link import DEFAULT_BAUDRATE, open_link
from .messages import ROBOT_KINDS, UI_KINDS, DataLog, Message, MessageStream, encode_message


class RelayServer:
    """One TCP client at a time (a new one replaces the old) <-> one serial_for_url link."""

    def __init__(self, serial_url: str, host: str = "127.0.0.1", port: int = 0,
                 baudrate: int = DEFAULT_BAUDRATE) -> None:
        self.serial_url = serial_url
        self.baudrate = baudrate
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(1)
        self.address = self._listener.getsockname()
        self._client: socket.socket | None = None
        self._client_lock = threading.Lock()
        self._serial: serial.SerialBase | None = None
        self._serial_lock = threading.Lock()
        self._to_robot = FrameEncoder()
        self._to_client = FrameEncoder()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.to_robot = 0       # messages relayed UI -> robot
        self.to_client = 0      # messages relayed robot -> UI
        self.serial_reopens = 0
        self.latest_log: DataLog | None = None

    @property
    def url(self) -> str:
        """The client library's URL for this server (pyserial's socket:// handler)."""
        return f"socket://{self.address[0]}:{self.address[1]}"

    def start(self) -> RelayServer:
        self._open_serial()
        for target, name in ((self._serve_clients, "relay-tcp"),
                             (self._serve_robot, "relay-serial")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=3)
        self._threads.clear()
        with self._client_lock:
            if self._client is not None:
                self._client.close()
                self._client = None
        self._listener.close()
        with self._serial_lock:
            if self._serial is not None:
                self._serial.close()
                self._serial = None

    def __enter__(self) -> RelayServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # serial side ---------------------------------------------------------------------------

    def _open_serial(self) -> None:
        with self._serial_lock:
            if self._serial is not None:
                try:
                    self._serial.close()
                except (serial.SerialException, OSError):
                    pass
                self._serial = None
            while not self._stop.is_set():
                try:
                    self._serial = open_link(self.serial_url, self.baudrate)
                    break
                except (serial.SerialException, OSError):
                    time.sleep(0.02)
            self._to_robot.reset()

    def _serial_failed(self) -> None:
        """Reopen the serial link, and hang up on the client: frames may have been lost on
        the way, so it must reconnect and resume from the robot's own sequence number."""
        self.serial_reopens += 1
        with self._client_lock:
            if self._client is not None:
                self._client.close()
                self._client = None
        self._open_serial()

    def _serve_robot(self) -> None:
        stream = MessageStream(ROBOT_KINDS)
        while not self._stop.is_set():
            port = self._serial
            if port is None:
                time.sleep(0.01)
                continue
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError):
                self._serial_failed()
                stream = MessageStream(ROBOT_KINDS)
                continue
            for message in stream.feed(data) if data else ():
                if isinstance(message, DataLog):
                    self.latest_log = message
                with self._client_lock:
                    if self._client is None:
                        continue
                    try:
                        self._client.sendall(encode_message(self._to_client, message))
                        self.to_client += 1
                    except OSError:
                        self._client.close()
                        self._client = None

    # TCP side ------------------------------------------------------------------------------

    def _serve_clients(self) -> None:
        stream = MessageStream(UI_KINDS)
        while not self._stop.is_set():
            readers = [self._listener] + ([self._client] if self._client is not None else [])
            readable, _, _ = select.select(readers, [], [], 0.05)
            if self._listener in readable:
                connection, _ = self._listener.accept()
                connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                with self._client_lock:
                    if self._client is not None:
                        self._client.close()
                    self._client = connection
                    self._to_client.reset()
                stream = MessageStream(UI_KINDS)
                continue
            client = self._client
            if client is None or client not in readable:
                continue
            try:
                data = client.recv(65536)
            except OSError:
                data = b""
            if not data:
                with self._client_lock:
                    if self._client is client:
                        client.close()
                        self._client = None
                continue
            for message in stream.feed(data):
                self._relay_to_robot(message)

    def _relay_to_robot(self, message: Message) -> None:
        for _attempt in range(2):
            port = self._serial
            try:
                if port is None:
                    raise serial.SerialException("serial link closed")
                port.write(encode_message(self._to_robot, message))
                self.to_robot += 1
                return
            except (serial.SerialException, OSError):
                self._serial_failed()
