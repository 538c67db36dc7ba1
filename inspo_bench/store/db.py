"""The results database (SQLAlchemy 2.0): one `runs` row per configuration, one `episodes` row per scene.

Users query these tables directly, so column names are part of the interface. Rows are written only
by the driver process, one transaction per finished episode, so an interruption never leaves a
partial row.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    String,
    Text,
    UniqueConstraint,
    create_engine,
    delete,
    event,
    func,
    inspect,
    select,
)
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.exc import ArgumentError, IntegrityError, OperationalError, ProgrammingError, SQLAlchemyError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column

from inspo_bench.core.errors import UserError
from inspo_bench.core.spec import config_hash as hash_config

SQLITE_TIMEOUT_S = 15.0  # how long a writer waits for a lock before giving up with one line


def now() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    pass


class Run(Base):
    __tablename__ = "runs"
    id: Mapped[int] = mapped_column(primary_key=True)
    config_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    suite: Mapped[str] = mapped_column(String(100))
    steerer: Mapped[str] = mapped_column(String(100))
    params: Mapped[dict[str, Any]] = mapped_column(JSON)
    policy: Mapped[str] = mapped_column(String(200))
    checkpoint_sha256: Mapped[str | None] = mapped_column(String(64))
    nominal: Mapped[bool] = mapped_column(Boolean, default=False)
    scene_seed: Mapped[int | None] = mapped_column(BigInteger)
    nfe: Mapped[int | None] = mapped_column(Integer)
    obs: Mapped[str | None] = mapped_column(String(20))
    config: Mapped[dict[str, Any]] = mapped_column(JSON)
    git_rev: Mapped[str | None] = mapped_column(String(64))
    versions: Mapped[dict[str, Any]] = mapped_column(JSON)
    host: Mapped[str | None] = mapped_column(String(200))
    status: Mapped[str] = mapped_column(String(20), default="running")
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=now)
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))


class Episode(Base):
    __tablename__ = "episodes"
    __table_args__ = (UniqueConstraint("run_id", "scene_index"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id"), index=True)
    scene_index: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)  # 32-bit unsigned: beyond PostgreSQL's INTEGER
    status: Mapped[str] = mapped_column(String(10))  # 'done' | 'failed'
    score: Mapped[float | None] = mapped_column(Float)
    task_score: Mapped[float | None] = mapped_column(Float)
    success: Mapped[bool | None] = mapped_column(Boolean)
    task_success: Mapped[bool | None] = mapped_column(Boolean)
    violated: Mapped[bool | None] = mapped_column(Boolean)
    violation_steps: Mapped[int | None] = mapped_column(Integer)
    steps: Mapped[int | None] = mapped_column(Integer)
    control_steps: Mapped[int | None] = mapped_column(Integer)
    plan_s_mean: Mapped[float | None] = mapped_column(Float)
    plan_s_std: Mapped[float | None] = mapped_column(Float)
    wall_s: Mapped[float | None] = mapped_column(Float)
    error: Mapped[str | None] = mapped_column(Text)
    extra: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    finished_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=now)


class RunDriver(Base):
    """Which driver process plays a run now (a lease renewed by its heartbeat) and how many scenes it plans:
    a second driver on the same run stops at once, and a run whose driver died shows as stale."""

    __tablename__ = "run_drivers"
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id"), primary_key=True)
    holder: Mapped[str] = mapped_column(String(300))  # "host pid"
    planned: Mapped[int] = mapped_column(Integer)
    heartbeat_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=now)
    active: Mapped[bool] = mapped_column(Boolean, default=True)


HEARTBEAT_S = 20.0  # a playing driver renews its lease this often
STALE_AFTER_S = 120.0  # a lease not renewed for this long belongs to a driver that died


def resolve_url(url: str | None) -> str:
    """The URL given, else $INSPO_DB, else the default under the results folder ($INSPO_HOME)."""
    if url is not None and not url.strip():
        raise UserError("--db is empty: give a database URL, or leave --db out for the default")
    return url or os.environ.get("INSPO_DB") or default_url()


def default_url() -> str:
    from inspo_bench.core.home import results_dir

    return f"sqlite:///{results_dir() / 'inspo.db'}"


def open_existing(url: str | None) -> Engine:
    """For commands that only read: a SQLite file that does not exist is an error, never created."""
    resolved = resolve_url(url)
    try:
        parsed = make_url(resolved)
    except ArgumentError:
        raise UserError(f"not a database URL: {safe_url(resolved)}") from None
    sqlite = parsed.get_backend_name() == "sqlite"
    if sqlite and parsed.database not in (None, "", ":memory:") and not Path(parsed.database).is_file():
        raise UserError(f"no database at {parsed.database} (run `inspo-bench run` first, or give --db)")
    try:
        engine = create_engine(resolved, connect_args={"timeout": SQLITE_TIMEOUT_S} if sqlite else {})
        tables = set(inspect(engine).get_table_names())
    except (SQLAlchemyError, ImportError) as exc:
        raise UserError(f"cannot open database {safe_url(resolved)}: {_reason(exc)}") from None
    if not {"runs", "episodes"} <= tables:
        raise UserError(f"{safe_url(resolved)} is not an inspo-bench results database (no runs table)")
    return engine


def row_values(row: Base) -> dict[str, Any]:
    """A stored row's columns as a plain dict (what tables and `show` print)."""
    return {column.name: row.__dict__.get(column.key) for column in row.__table__.columns}


def planned(lease: RunDriver | None) -> int | None:
    """How many episodes the run's driver planned (None: a run stored before leases existed)."""
    return None if lease is None else lease.planned


def read_leases(session: Session) -> dict[int, RunDriver]:
    """The runs' leases; none in a database made before leases existed (read-only commands never add tables)."""
    if not inspect(session.get_bind()).has_table(RunDriver.__tablename__):
        return {}
    return {d.run_id: d for d in session.scalars(select(RunDriver))}


def safe_url(url: str) -> str:
    """The URL for messages: never print a password."""
    try:
        return make_url(url).render_as_string(hide_password=True)
    except ArgumentError:
        return "<unparsable URL>"


def open_db(url: str | None = None) -> Engine:
    """An engine with the tables created; any failure to open or write is a one-line UserError."""
    url = resolve_url(url)
    try:
        parsed = make_url(url)
    except ArgumentError:
        raise UserError(f"not a database URL: {safe_url(url)}") from None
    sqlite = parsed.get_backend_name() == "sqlite"
    if sqlite and parsed.database not in (None, "", ":memory:"):
        folder = Path(parsed.database).parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create database folder {folder}: {exc.strerror}") from None
    try:
        engine = create_engine(url, connect_args={"timeout": SQLITE_TIMEOUT_S} if sqlite else {})
        if sqlite:
            event.listen(engine, "connect", _sqlite_pragmas)
        _create_tables(engine)
    except (SQLAlchemyError, ImportError) as exc:
        raise UserError(f"cannot open database {safe_url(url)}: {_reason(exc)}") from None
    return engine


def _create_tables(engine: Engine) -> None:
    """Create missing tables; a second driver creating them at the same instant just finds them."""
    try:
        Base.metadata.create_all(engine)
    except (IntegrityError, ProgrammingError):
        Base.metadata.create_all(engine)


def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
    cursor = dbapi_conn.cursor()
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.close()


def _reason(exc: BaseException) -> str:
    orig = getattr(exc, "orig", None)
    return str(orig if orig is not None else exc).splitlines()[0]


def db_error(exc: SQLAlchemyError, url: str) -> UserError:
    """Translate a database failure during a run (locked, read-only, gone) into one line."""
    kind = "database is locked" if isinstance(exc, OperationalError) and "locked" in str(exc) else _reason(exc)
    return UserError(f"database {safe_url(url)}: {kind}")


def get_or_create_run(engine: Engine, config_hash: str, fields: dict[str, Any],
                      upgrade: Callable[[dict[str, Any]], dict[str, Any] | None] | None = None) -> Run:
    """The run of this configuration, created if new; two drivers creating it at once get the same row.

    `upgrade` rewrites a stored config made by an older version of the harness into today's form; a run
    whose rewritten config hashes to `config_hash` is the same run, adopted under its new hash (a config
    already in today's form rewrites to itself, so it never matches here: it was found by its hash)."""
    for attempt in range(2):
        with Session(engine, expire_on_commit=False) as session:
            run = session.scalars(select(Run).where(Run.config_hash == config_hash)).first()
            if run is None and upgrade is not None:
                run = _adopt_stored(session, config_hash, fields, upgrade)
            if run is None:
                run = Run(config_hash=config_hash, **fields)
                session.add(run)
            else:
                run.status = "running"
                run.finished_at = None
            try:
                session.commit()
                return run
            except IntegrityError:  # another driver inserted the same configuration first
                session.rollback()
                if attempt:
                    raise
    raise AssertionError("unreachable")


def _adopt_stored(session: Session, config_hash: str, fields: dict[str, Any],
                  upgrade: Callable[[dict[str, Any]], dict[str, Any] | None]) -> Run | None:
    for run in session.scalars(select(Run).where(Run.suite == fields["suite"])):
        new = upgrade(run.config)
        if new is not None and hash_config(new) == config_hash:
            run.config_hash, run.config, run.params, run.steerer = config_hash, new, new["params"], new["steerer"]
            return run
    return None


def find_run(engine: Engine, config_hash: str) -> int | None:
    """The id of the run stored under this config hash, or None."""
    with Session(engine) as session:
        return session.scalars(select(Run.id).where(Run.config_hash == config_hash)).first()


def finished_scenes(engine: Engine, run_id: int) -> set[int]:
    """Scenes that need no re-run: their episode finished without an exception."""
    with Session(engine) as session:
        rows = session.scalars(select(Episode.scene_index).where(Episode.run_id == run_id,
                                                                 Episode.status == "done"))
        return set(rows)


def write_episode(engine: Engine, run_id: int, values: dict[str, Any]) -> None:
    """One transaction per episode; an earlier row of the same scene (a failed attempt, or the same episode
    written by a second driver racing on this run) is replaced, so a scene never has two rows."""
    for attempt in range(3):
        try:
            with Session(engine) as session, session.begin():
                session.execute(delete(Episode).where(Episode.run_id == run_id,
                                                      Episode.scene_index == values["scene_index"]))
                session.add(Episode(run_id=run_id, **values))
            return
        except IntegrityError:  # the other driver's row committed between our delete and insert
            if attempt == 2:
                raise


def holder_id() -> str:
    return f"{socket.gethostname()} {os.getpid()}"


def claim_run(engine: Engine, run_id: int, planned: int, holder: str) -> None:
    """Take the run's lease, or a UserError naming the live driver that holds it (no episode played twice)."""
    for attempt in range(2):
        try:
            with Session(engine) as session, session.begin():
                lease = session.get(RunDriver, run_id)
                if lease is not None and lease.active and lease.holder != holder and not lease_dead(lease):
                    raise UserError(f"run {run_id} is being played by another driver ({lease.holder}, heartbeat "
                                    f"{seconds_since(lease.heartbeat_at):.0f} s ago); wait for it or stop it")
                if lease is None:
                    session.add(RunDriver(run_id=run_id, holder=holder, planned=planned))
                else:
                    lease.holder, lease.planned, lease.heartbeat_at, lease.active = holder, planned, now(), True
            return
        except IntegrityError:  # another driver inserted its lease first: read it again
            if attempt:
                raise


def renew_lease(engine: Engine, run_id: int, holder: str) -> None:
    with Session(engine) as session, session.begin():
        lease = session.get(RunDriver, run_id)
        if lease is not None and lease.holder == holder:
            lease.heartbeat_at = now()


def release_run(engine: Engine, run_id: int, holder: str) -> None:
    with Session(engine) as session, session.begin():
        lease = session.get(RunDriver, run_id)
        if lease is not None and lease.holder == holder:
            lease.active = False


def seconds_since(moment: datetime) -> float:
    return (now() - (moment if moment.tzinfo else moment.replace(tzinfo=UTC))).total_seconds()


def lease_dead(lease: RunDriver) -> bool:
    """Not renewed for STALE_AFTER_S, or held by a process of this host that no longer exists."""
    if seconds_since(lease.heartbeat_at) > STALE_AFTER_S:
        return True
    host, _, pid = lease.holder.rpartition(" ")
    return host == socket.gethostname() and pid.isdigit() and not _alive(int(pid))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_state(run: Run, lease: RunDriver | None) -> str:
    """The run's status as users see it: a 'running' run whose driver is gone is 'stale'."""
    if run.status == "running" and (lease is None or not lease.active or lease_dead(lease)):
        return "stale"
    return run.status


def list_runs(engine: Engine, suite: str | None = None) -> list[dict[str, Any]]:
    """Every run (of `suite`) as a plain dict: what ran, episodes finished of planned, status as users see it."""
    with Session(engine) as session:
        query = select(Run).order_by(Run.id)
        if suite:
            query = query.where(Run.suite == suite)
        leases = read_leases(session)
        counts = dict(session.execute(select(Episode.run_id, func.count()).where(Episode.status == "done")
                                      .group_by(Episode.run_id)).all())
        return [{"id": r.id, "suite": r.suite, "steerer": r.steerer, "params": r.params, "policy": r.policy,
                 "nominal": r.nominal, "scene_seed": r.scene_seed, "nfe": r.nfe, "finished": counts.get(r.id, 0),
                 "planned": planned(leases.get(r.id)), "status": run_state(r, leases.get(r.id)),
                 "created": r.created_at.isoformat(timespec="seconds") if r.created_at else None}
                for r in session.scalars(query)]


def set_run_status(engine: Engine, run_id: int, status: str) -> None:
    with Session(engine) as session, session.begin():
        run = session.get(Run, run_id)
        run.status = status
        run.finished_at = now() if status == "finished" else None
