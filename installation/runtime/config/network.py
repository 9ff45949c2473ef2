"""Where the gallery listens and sends: ``HOST:PORT`` values, loopback, [status] and [osc].

Apart from the other sections because the status server and OSC read these addresses too
(:func:`parse_listen`, :func:`is_loopback`), and because both sections share one rule: an
address other machines can reach needs a token or an allow list.
"""
from __future__ import annotations

import ipaddress
import re

from pydantic import field_validator, model_validator

from installation.runtime.config.values import Section, keyed_error, toml_value


def parse_listen(text: str) -> tuple[str, int]:
    """``"127.0.0.1:8321"``, ``"[::1]:8321"``, ``"0.0.0.0:0"`` -> (host, port)."""
    match = re.fullmatch(r"\[([0-9a-fA-F:.]+)\]:(\d+)|([^:\[\]]*):(\d+)", text)
    if not match or int(match[2] or match[4]) > 65535:
        raise ValueError(f"{toml_value(text)} is not HOST:PORT; write e.g. \"127.0.0.1:8321\"")
    return (match[1] or match[3]), int(match[2] or match[4])


def is_loopback(host: str) -> bool:
    """Only this machine can reach ``host``. A name other than localhost counts as public."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class StatusSection(Section):
    listen: str = "127.0.0.1:8321"
    token: str | None = None  # required when listen is not a loopback address

    @field_validator("listen")
    @classmethod
    def _listen(cls, value: str) -> str:
        parse_listen(value)
        return value

    @field_validator("token")
    @classmethod
    def _token(cls, value: str | None) -> str | None:
        if value is not None and (len(value) < 16 or re.search(r"\s", value)):
            raise ValueError("must be at least 16 characters without spaces; make one with "
                             "`python -c 'import secrets; print(secrets.token_urlsafe())'`")
        return value

    @model_validator(mode="after")
    def _token_off_loopback(self) -> "StatusSection":
        if self.token is None and not is_loopback(self.host):
            raise keyed_error("token", f"is required because listen = {toml_value(self.listen)} is "
                              "reachable from other machines; set a token (`python -c "
                              "'import secrets; print(secrets.token_urlsafe())'`) or listen on "
                              "127.0.0.1")
        return self

    @property
    def host(self) -> str:
        return parse_listen(self.listen)[0]

    @property
    def port(self) -> int:
        return parse_listen(self.listen)[1]


class OscSection(Section):
    """OSC in (off unless ``listen`` is set; off loopback only from ``allow``) and out."""

    listen: str | None = None  # e.g. "127.0.0.1:9000"
    allow: list[str] = []  # addresses, besides this machine, that may send
    send: list[str] = []  # "HOST:PORT" targets of /vt/clip, /vt/jump, /vt/recording, /vt/visitor

    @field_validator("listen")
    @classmethod
    def _listen(cls, value: str | None) -> str | None:
        if value is not None:
            parse_listen(value)
        return value

    @field_validator("allow")
    @classmethod
    def _allow(cls, value: list[str]) -> list[str]:
        for item in value:
            try:
                ipaddress.ip_address(item)
            except ValueError:
                raise ValueError(f"{toml_value(item)} is not an IP address; list addresses, "
                                 "e.g. allow = [\"192.168.1.20\"]") from None
        return value

    @field_validator("send")
    @classmethod
    def _send(cls, value: list[str]) -> list[str]:
        for item in value:
            if parse_listen(item)[1] == 0:
                raise ValueError(f"{toml_value(item)}: port 0 is nowhere to send to; give the "
                                 "receiver's port, e.g. \"127.0.0.1:9001\"")
        return value

    @model_validator(mode="after")
    def _allow_off_loopback(self) -> "OscSection":
        off_loopback = self.listen is not None and not is_loopback(parse_listen(self.listen)[0])
        if off_loopback and not self.allow:
            raise keyed_error("allow", f"is required because listen = {toml_value(self.listen)} is "
                              "reachable from other machines; list the addresses that may send "
                              "(allow = [\"192.168.1.20\"]) or listen on 127.0.0.1")
        return self
