from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class StateSample(_message.Message):
    __slots__ = ("sender", "step", "time", "x", "z", "wall_time", "count", "h")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_FIELD_NUMBER: _ClassVar[int]
    COUNT_FIELD_NUMBER: _ClassVar[int]
    H_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    x: _containers.RepeatedScalarFieldContainer[float]
    z: _containers.RepeatedScalarFieldContainer[float]
    wall_time: float
    count: int
    h: float
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., x: _Optional[_Iterable[float]] = ..., z: _Optional[_Iterable[float]] = ..., wall_time: _Optional[float] = ..., count: _Optional[int] = ..., h: _Optional[float] = ...) -> None: ...

class LinkStat(_message.Message):
    __slots__ = ("src", "received", "lost", "mean_age_steps", "max_age_steps")
    SRC_FIELD_NUMBER: _ClassVar[int]
    RECEIVED_FIELD_NUMBER: _ClassVar[int]
    LOST_FIELD_NUMBER: _ClassVar[int]
    MEAN_AGE_STEPS_FIELD_NUMBER: _ClassVar[int]
    MAX_AGE_STEPS_FIELD_NUMBER: _ClassVar[int]
    src: int
    received: int
    lost: int
    mean_age_steps: float
    max_age_steps: int
    def __init__(self, src: _Optional[int] = ..., received: _Optional[int] = ..., lost: _Optional[int] = ..., mean_age_steps: _Optional[float] = ..., max_age_steps: _Optional[int] = ...) -> None: ...

class Telemetry(_message.Message):
    __slots__ = ("sender", "first_step", "time", "count", "m", "u", "s", "v", "gain", "sigma", "links", "deadline_misses", "malformed", "profile", "z")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    FIRST_STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    COUNT_FIELD_NUMBER: _ClassVar[int]
    M_FIELD_NUMBER: _ClassVar[int]
    U_FIELD_NUMBER: _ClassVar[int]
    S_FIELD_NUMBER: _ClassVar[int]
    V_FIELD_NUMBER: _ClassVar[int]
    GAIN_FIELD_NUMBER: _ClassVar[int]
    SIGMA_FIELD_NUMBER: _ClassVar[int]
    LINKS_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_MISSES_FIELD_NUMBER: _ClassVar[int]
    MALFORMED_FIELD_NUMBER: _ClassVar[int]
    PROFILE_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    sender: int
    first_step: int
    time: float
    count: int
    m: int
    u: _containers.RepeatedScalarFieldContainer[float]
    s: _containers.RepeatedScalarFieldContainer[float]
    v: _containers.RepeatedScalarFieldContainer[float]
    gain: _containers.RepeatedScalarFieldContainer[float]
    sigma: _containers.RepeatedScalarFieldContainer[int]
    links: _containers.RepeatedCompositeFieldContainer[LinkStat]
    deadline_misses: int
    malformed: int
    profile: Profile
    z: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, sender: _Optional[int] = ..., first_step: _Optional[int] = ..., time: _Optional[float] = ..., count: _Optional[int] = ..., m: _Optional[int] = ..., u: _Optional[_Iterable[float]] = ..., s: _Optional[_Iterable[float]] = ..., v: _Optional[_Iterable[float]] = ..., gain: _Optional[_Iterable[float]] = ..., sigma: _Optional[_Iterable[int]] = ..., links: _Optional[_Iterable[_Union[LinkStat, _Mapping]]] = ..., deadline_misses: _Optional[int] = ..., malformed: _Optional[int] = ..., profile: _Optional[_Union[Profile, _Mapping]] = ..., z: _Optional[_Iterable[float]] = ...) -> None: ...

class Profile(_message.Message):
    __slots__ = ("steps", "wall_s", "controller_s", "plant_s", "encode_s", "publish_s", "decode_s", "wait_neighbours_s", "wait_grant_s", "control_s", "telemetry_s", "sleep_s", "other_s", "cpu_user_s", "cpu_system_s", "voluntary_switches", "involuntary_switches", "messages_published", "messages_received")
    STEPS_FIELD_NUMBER: _ClassVar[int]
    WALL_S_FIELD_NUMBER: _ClassVar[int]
    CONTROLLER_S_FIELD_NUMBER: _ClassVar[int]
    PLANT_S_FIELD_NUMBER: _ClassVar[int]
    ENCODE_S_FIELD_NUMBER: _ClassVar[int]
    PUBLISH_S_FIELD_NUMBER: _ClassVar[int]
    DECODE_S_FIELD_NUMBER: _ClassVar[int]
    WAIT_NEIGHBOURS_S_FIELD_NUMBER: _ClassVar[int]
    WAIT_GRANT_S_FIELD_NUMBER: _ClassVar[int]
    CONTROL_S_FIELD_NUMBER: _ClassVar[int]
    TELEMETRY_S_FIELD_NUMBER: _ClassVar[int]
    SLEEP_S_FIELD_NUMBER: _ClassVar[int]
    OTHER_S_FIELD_NUMBER: _ClassVar[int]
    CPU_USER_S_FIELD_NUMBER: _ClassVar[int]
    CPU_SYSTEM_S_FIELD_NUMBER: _ClassVar[int]
    VOLUNTARY_SWITCHES_FIELD_NUMBER: _ClassVar[int]
    INVOLUNTARY_SWITCHES_FIELD_NUMBER: _ClassVar[int]
    MESSAGES_PUBLISHED_FIELD_NUMBER: _ClassVar[int]
    MESSAGES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    steps: int
    wall_s: float
    controller_s: float
    plant_s: float
    encode_s: float
    publish_s: float
    decode_s: float
    wait_neighbours_s: float
    wait_grant_s: float
    control_s: float
    telemetry_s: float
    sleep_s: float
    other_s: float
    cpu_user_s: float
    cpu_system_s: float
    voluntary_switches: int
    involuntary_switches: int
    messages_published: int
    messages_received: int
    def __init__(self, steps: _Optional[int] = ..., wall_s: _Optional[float] = ..., controller_s: _Optional[float] = ..., plant_s: _Optional[float] = ..., encode_s: _Optional[float] = ..., publish_s: _Optional[float] = ..., decode_s: _Optional[float] = ..., wait_neighbours_s: _Optional[float] = ..., wait_grant_s: _Optional[float] = ..., control_s: _Optional[float] = ..., telemetry_s: _Optional[float] = ..., sleep_s: _Optional[float] = ..., other_s: _Optional[float] = ..., cpu_user_s: _Optional[float] = ..., cpu_system_s: _Optional[float] = ..., voluntary_switches: _Optional[int] = ..., involuntary_switches: _Optional[int] = ..., messages_published: _Optional[int] = ..., messages_received: _Optional[int] = ...) -> None: ...

class Grant(_message.Message):
    __slots__ = ("sender", "until_step", "time", "start_wall", "lookahead")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    UNTIL_STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    START_WALL_FIELD_NUMBER: _ClassVar[int]
    LOOKAHEAD_FIELD_NUMBER: _ClassVar[int]
    sender: int
    until_step: int
    time: float
    start_wall: float
    lookahead: int
    def __init__(self, sender: _Optional[int] = ..., until_step: _Optional[int] = ..., time: _Optional[float] = ..., start_wall: _Optional[float] = ..., lookahead: _Optional[int] = ...) -> None: ...

class Edge(_message.Message):
    __slots__ = ("dst", "src", "weight")
    DST_FIELD_NUMBER: _ClassVar[int]
    SRC_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_FIELD_NUMBER: _ClassVar[int]
    dst: int
    src: int
    weight: float
    def __init__(self, dst: _Optional[int] = ..., src: _Optional[int] = ..., weight: _Optional[float] = ...) -> None: ...

class Topology(_message.Message):
    __slots__ = ("sender", "step", "time", "epoch", "graph_index", "graph_name", "hold_step", "edges")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    EPOCH_FIELD_NUMBER: _ClassVar[int]
    GRAPH_INDEX_FIELD_NUMBER: _ClassVar[int]
    GRAPH_NAME_FIELD_NUMBER: _ClassVar[int]
    HOLD_STEP_FIELD_NUMBER: _ClassVar[int]
    EDGES_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    epoch: int
    graph_index: int
    graph_name: str
    hold_step: int
    edges: _containers.RepeatedCompositeFieldContainer[Edge]
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., epoch: _Optional[int] = ..., graph_index: _Optional[int] = ..., graph_name: _Optional[str] = ..., hold_step: _Optional[int] = ..., edges: _Optional[_Iterable[_Union[Edge, _Mapping]]] = ...) -> None: ...

class LinkImpairment(_message.Message):
    __slots__ = ("src", "dst", "delay", "jitter", "loss", "burst", "p_gb", "p_bg", "loss_good", "loss_bad", "is_default")
    SRC_FIELD_NUMBER: _ClassVar[int]
    DST_FIELD_NUMBER: _ClassVar[int]
    DELAY_FIELD_NUMBER: _ClassVar[int]
    JITTER_FIELD_NUMBER: _ClassVar[int]
    LOSS_FIELD_NUMBER: _ClassVar[int]
    BURST_FIELD_NUMBER: _ClassVar[int]
    P_GB_FIELD_NUMBER: _ClassVar[int]
    P_BG_FIELD_NUMBER: _ClassVar[int]
    LOSS_GOOD_FIELD_NUMBER: _ClassVar[int]
    LOSS_BAD_FIELD_NUMBER: _ClassVar[int]
    IS_DEFAULT_FIELD_NUMBER: _ClassVar[int]
    src: int
    dst: int
    delay: float
    jitter: float
    loss: float
    burst: bool
    p_gb: float
    p_bg: float
    loss_good: float
    loss_bad: float
    is_default: bool
    def __init__(self, src: _Optional[int] = ..., dst: _Optional[int] = ..., delay: _Optional[float] = ..., jitter: _Optional[float] = ..., loss: _Optional[float] = ..., burst: _Optional[bool] = ..., p_gb: _Optional[float] = ..., p_bg: _Optional[float] = ..., loss_good: _Optional[float] = ..., loss_bad: _Optional[float] = ..., is_default: _Optional[bool] = ...) -> None: ...

class NetworkUpdate(_message.Message):
    __slots__ = ("sender", "step", "time", "links", "self_delay")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    LINKS_FIELD_NUMBER: _ClassVar[int]
    SELF_DELAY_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    links: _containers.RepeatedCompositeFieldContainer[LinkImpairment]
    self_delay: float
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., links: _Optional[_Iterable[_Union[LinkImpairment, _Mapping]]] = ..., self_delay: _Optional[float] = ...) -> None: ...

class AgentStatus(_message.Message):
    __slots__ = ("sender", "step", "time", "kind", "epoch", "message", "subscriptions", "z", "x")
    class Kind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
        __slots__ = ()
        UNKNOWN: _ClassVar[AgentStatus.Kind]
        READY: _ClassVar[AgentStatus.Kind]
        WIRED: _ClassVar[AgentStatus.Kind]
        REACHED: _ClassVar[AgentStatus.Kind]
        DONE: _ClassVar[AgentStatus.Kind]
        ERROR: _ClassVar[AgentStatus.Kind]
    UNKNOWN: AgentStatus.Kind
    READY: AgentStatus.Kind
    WIRED: AgentStatus.Kind
    REACHED: AgentStatus.Kind
    DONE: AgentStatus.Kind
    ERROR: AgentStatus.Kind
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    EPOCH_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    SUBSCRIPTIONS_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    kind: AgentStatus.Kind
    epoch: int
    message: str
    subscriptions: _containers.RepeatedScalarFieldContainer[int]
    z: _containers.RepeatedScalarFieldContainer[float]
    x: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., kind: _Optional[_Union[AgentStatus.Kind, str]] = ..., epoch: _Optional[int] = ..., message: _Optional[str] = ..., subscriptions: _Optional[_Iterable[int]] = ..., z: _Optional[_Iterable[float]] = ..., x: _Optional[_Iterable[float]] = ...) -> None: ...

class Event(_message.Message):
    __slots__ = ("sender", "step", "time", "kind", "text", "agents")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    kind: str
    text: str
    agents: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., kind: _Optional[str] = ..., text: _Optional[str] = ..., agents: _Optional[_Iterable[int]] = ...) -> None: ...

class Stop(_message.Message):
    __slots__ = ("sender", "step", "time", "reason", "error")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    reason: str
    error: bool
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., reason: _Optional[str] = ..., error: _Optional[bool] = ...) -> None: ...

class FaultCommand(_message.Message):
    __slots__ = ("sender", "step", "time", "agent", "kind", "until_step", "until")
    SENDER_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    UNTIL_STEP_FIELD_NUMBER: _ClassVar[int]
    UNTIL_FIELD_NUMBER: _ClassVar[int]
    sender: int
    step: int
    time: float
    agent: int
    kind: str
    until_step: int
    until: float
    def __init__(self, sender: _Optional[int] = ..., step: _Optional[int] = ..., time: _Optional[float] = ..., agent: _Optional[int] = ..., kind: _Optional[str] = ..., until_step: _Optional[int] = ..., until: _Optional[float] = ...) -> None: ...
