"""What every `cdm` command shares: the app, output options, error handling, writing files.

Heavy modules (numpy, pydantic, rich) are imported inside the functions that
need them so that `cdm --help` and shell completion start fast.
"""

from __future__ import annotations

import errno
import functools
import io
import os
import signal
import sys
import warnings
from collections.abc import Callable, Iterable
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from typer.core import TyperCommand, TyperGroup

from ..errors import ArgumentError, CdmError
from ..io.files import EMPTY_PATH
from ..limits import MAX_ORDER
from ..numerals import is_number, parse_number, parse_whole
from .streams import StandardOutputError

EXIT_CODES_HELP = (
    "Exit codes: 0 done, the loop stable and every stated requirement and target met; 1 computed, "
    "but a requirement or the target is not met, a loop (nominal, varied or sampled) is unstable, "
    "or the design is degenerate (phase margin under 1 deg, Ms or Mt over 100); the report is "
    "still written; 2 bad command line or bad spec; 3 no feasible design, or the numbers leave "
    "floating point; 4 internal consistency check failed (a bug)."
)
METRICS_HELP = (
    "Step metrics: rise time 10-90 % of the final value, crossings located exactly on the "
    "analytic response; settling time in the 2 % band; overshoot in % of the final value."
)

# typer ships its own click: its exception classes are reached through the public BadParameter.
UsageError = typer.BadParameter.__mro__[1]
ClickException = typer.BadParameter.__mro__[2]
assert (UsageError.__name__, ClickException.__name__) == ("UsageError", "ClickException")


def _option_names(ctx) -> list[str]:
    return [name for param in ctx.command.params for name in getattr(param, "opts", []) if name.startswith("-")]


def _did_you_mean(name: str, ctx) -> str:
    import difflib

    close = difflib.get_close_matches(name, _option_names(ctx) if ctx is not None else [], n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _param_name(param) -> str:
    opts = [o for o in getattr(param, "opts", []) if o.startswith("--")]
    return opts[0] if opts else (param.name or "").upper()


def _coercion_message(exc, value_hint: str) -> str:
    """The reason a value was refused, in our words (typer coerces through pydantic)."""
    errors = exc.errors() if hasattr(exc, "errors") else []
    if not errors:
        return value_hint
    error = errors[0]
    kind, got, ctx = error.get("type", ""), error.get("input"), error.get("ctx") or {}
    shown = f"{got!r}" if isinstance(got, str) else str(got)
    if kind.startswith("int_"):
        return f"expected a whole number, got {shown}"
    if kind.startswith("float_"):
        return f"expected a number, got {shown}"
    if kind.startswith("bool_"):
        return f"expected true or false, got {shown}"
    bounds = {
        "greater_than_equal": ("at least", "ge"),
        "greater_than": ("above", "gt"),
        "less_than_equal": ("at most", "le"),
        "less_than": ("below", "lt"),
    }
    if kind in bounds:
        word, key = bounds[kind]
        return f"{got} is out of range: it must be {word} {ctx.get(key)}"
    text = str(error.get("msg", value_hint))
    return text.replace("Value error, ", "").replace("Input should be", "expected")


def usage_message(exc) -> str:
    """One line for a command-line error: the option named, the reason in plain words."""
    ctx = getattr(exc, "ctx", None)
    option = getattr(exc, "option_name", None)
    if option is not None and type(exc).__name__ == "NoSuchOption":
        return f"no such option: {option}{_did_you_mean(option, ctx)}"
    param = getattr(exc, "param", None)
    message = exc.message
    if type(exc).__name__ == "MissingParameter" and param is not None:
        kind = "option" if getattr(param, "opts", [""])[0].startswith("-") else "argument"
        return f"missing {kind} {_param_name(param)}"
    if isinstance(exc, typer.BadParameter):
        cause = exc.__cause__
        if cause is not None and type(cause).__name__ == "ValidationError":
            message = _coercion_message(cause, message)
        message = message.replace("Input should be", "expected")
        return f"{_param_name(param)}: {message}" if param is not None else message
    if type(exc).__name__ == "NoSuchCommand" or message.startswith("No such command"):
        return message[0].lower() + message[1:].rstrip(".")
    return message[0].lower() + message[1:] if message[:1].isupper() and message[1:2].islower() else message


def _show_usage_error(exc, file=None) -> None:
    ctx = getattr(exc, "ctx", None)
    where = f"{ctx.command_path} -h" if ctx is not None else getattr(exc, "cdm_help", "cdm -h")
    _say(f"cdm: error: {_printable(usage_message(exc).rstrip('.'))}\nTry '{where}' for help.\n")


def _restyle(exc):
    """Usage errors speak as every other error: `cdm: error: ...`, exit 2."""
    if isinstance(exc, UsageError) and type(exc).__name__ != "NoArgsIsHelpError":  # that one shows the help
        exc.show = _show_usage_error.__get__(exc)
        exc.exit_code = 2
    return exc


COMPLETION_SHELLS = ("bash", "zsh", "fish", "powershell", "pwsh")


class CdmGroup(TyperGroup):
    """The top-level group: usage errors raised anywhere below it get the one error style."""

    def make_context(self, *args, **kwargs):
        try:
            return super().make_context(*args, **kwargs)
        except ClickException as exc:
            raise _restyle(exc)  # noqa: B904 - the same exception, whose __cause__ the message reads

    def parse_args(self, ctx, args):
        # typer's --install-completion and --show-completion are flags for the current shell: a shell
        # named after them had been taken for a command and ignored (bash came out for zsh and fish).
        for position, word in enumerate(args[:-1]):
            if word in ("--install-completion", "--show-completion") and not ctx.resilient_parsing:
                shell = args[position + 1]
                if shell not in COMPLETION_SHELLS:
                    raise _restyle(
                        UsageError(
                            f"{word} takes the name of a shell ({', '.join(COMPLETION_SHELLS)}) "
                            f"or nothing (the current shell), not {shell!r}",
                            ctx,
                        )
                    )
                from typer import completion

                handler = completion.install_callback if word == "--install-completion" else completion.show_callback
                handler(ctx, None, shell)
        return super().parse_args(ctx, args)

    def invoke(self, ctx):
        # The command's name, for the help hint of errors raised before its context exists.
        words = [*getattr(ctx, "_protected_args", []), *ctx.args]
        try:
            return super().invoke(ctx)
        except ClickException as exc:
            if words and words[0] in self.commands:
                exc.cdm_help = f"{ctx.command_path} {words[0]} -h"
            raise _restyle(exc)  # noqa: B904 - the same exception, whose __cause__ the message reads


class CdmCommand(TyperCommand):
    """Every `cdm` command: the words given to paths and numbers are checked as typed, before
    typer converts them.

    Converted, an empty path is Path('') == Path('.'), the current folder, and `1_0` is 10
    (typer reads numbers through pydantic, which takes underscores as Python does); so the
    command line is parsed once more to see each word as it was given.
    """

    def parse_args(self, ctx, args):
        if not ctx.resilient_parsing:  # shell completion parses half-typed lines
            given, _, _ = self.make_parser(ctx).parse_args(args=list(args))
            for param in self.get_params(ctx):
                _check_word(ctx, param, given.get(param.name))
        return super().parse_args(ctx, args)


def _check_word(ctx, param, word) -> None:
    descriptor = getattr(param, "type_descriptor", None)
    if not isinstance(word, str) or descriptor is None:
        return
    if descriptor.is_path and word == "":
        raise typer.BadParameter(f"{EMPTY_PATH}; give a file name", ctx=ctx, param=param)
    if descriptor.annotation in (int, float) and not is_number(word):  # worded as _coercion_message
        kind = "a whole number" if descriptor.annotation is int else "a number"
        raise typer.BadParameter(f"expected {kind}, got {word!r}", ctx=ctx, param=param)


class CoefficientCommand(CdmCommand):
    """A command whose arguments are coefficients, negative ones too (with ignore_unknown_options,
    `-2` is a number, not an option).

    A word such as `--fromat` is still named as a mistyped option, not reported as a bad number.
    """

    def parse_args(self, ctx, args):
        after_end = args[args.index("--") + 1 :] if "--" in args else []  # words after -- are never options
        rest = super().parse_args(ctx, args)
        for value in ctx.params.get("coefficients") or []:
            # -2 and -inf are numbers, and -1_0 a mistyped one (the API names it as such)
            if value.startswith("-") and not (is_number(value) or value[1:2].isdigit() or value[1:2] == "."):
                if value in after_end:
                    raise UsageError(
                        f"{value} comes after --, where every word is a coefficient: give the options before --", ctx
                    )
                raise UsageError(f"no such option: {value}{_did_you_mean(value, ctx)}", ctx)
        return rest


def examples(*lines: str) -> str:
    """The Examples block closing a command's help, one command a line (\\b keeps click from rewrapping it)."""
    return "Examples:\n\n\b\n" + "\n".join(f"  {line}" for line in lines)


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        try:
            sys.stdout.write(f"cdm {__version__}\n")
            sys.stdout.flush()  # here, not at exit, where a failure would be exit 120 and a traceback
        except OSError as exc:
            _stdout_failed(exc)
        raise typer.Exit()


class CdmTyper(typer.Typer):
    """The app as a process runs it: its standard streams made safe first (cli.streams), and a
    failure to write standard output outside a command (the help, --version) is exit 2 as inside one."""

    def __call__(self, *args, **kwargs):
        from . import streams

        streams.prepare()
        try:
            return super().__call__(*args, **kwargs)
        except StandardOutputError as exc:
            try:
                _stdout_failed(exc)
            except CdmError as error:
                _say(f"cdm: error: {error}\n")
                sys.exit(error.exit_code)
            except typer.Exit as done:
                sys.exit(done.exit_code)
        except CdmError as exc:
            _say(f"cdm: error: {_printable(str(exc))}\n")
            sys.exit(exc.exit_code)


def build_app() -> typer.Typer:
    """The `cdm` app without its commands (cdm_cli.cli adds each group's COMMANDS)."""
    app = CdmTyper(
        name="cdm",
        cls=CdmGroup,
        no_args_is_help=True,
        add_completion=True,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
        context_settings={"help_option_names": ["-h", "--help"]},
    )

    @app.callback(
        help="Controller design by the Coefficient Diagram Method. " + EXIT_CODES_HELP,
        epilog=examples(
            "cdm init drive.yaml && cdm design drive.yaml",
            "cdm design -h",
            "cdm --install-completion zsh   # completion for zsh, bash, fish; none: this shell",
        ),
    )
    def _main(
        version: Annotated[
            bool, typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version and exit.")
        ] = False,
    ) -> None:
        pass

    return app


def command(name: str | None = None, **settings) -> Callable:
    """A command's Typer settings (help, epilog, ...), kept on the function beside its code;
    `add_commands` registers it on the app."""

    def keep(function: Callable) -> Callable:
        function.command_settings = (name, settings)  # type: ignore[attr-defined]  # kept on the function
        return function

    return keep


def add_commands(app: typer.Typer, commands: Iterable[Callable]) -> None:
    """Register functions marked by `command` on the app, in the order given, each a CdmCommand
    unless it names a class of its own."""
    for function in commands:
        name, settings = function.command_settings  # type: ignore[attr-defined]  # set by `command`
        app.command(name, **{"cls": CdmCommand, **settings})(function)


class Format(str, Enum):
    """Every output format; html only for the commands with a review page (ReviewFormatOption)."""

    table = "table"
    json = "json"
    csv = "csv"
    markdown = "markdown"
    html = "html"


class TextFormat(str, Enum):
    """The choices of the commands without a review page."""

    table = "table"
    json = "json"
    csv = "csv"
    markdown = "markdown"


REVIEW_COMMANDS = "design, tune, vary, simulate and identify"


def as_format(value: TextFormat | None) -> Format | None:
    """A TextFormat choice as the Format member the commands compare against."""
    return value if value is None else Format(value.value)


def refuse_html(value: Format) -> Format:
    """A guard where no page is written: html reaches no other output."""
    if value is Format.html:
        raise typer.BadParameter(
            f"html: the review page is written by {REVIEW_COMMANDS}; give table, json, csv or markdown"
        )
    return value


if TYPE_CHECKING:  # what a command receives: the callback turns the TextFormat choice into its Format
    FormatOption = Format
else:
    FormatOption = Annotated[
        TextFormat,
        typer.Option(
            "--format",
            "-f",
            callback=as_format,
            help="table for people (fits COLUMNS); json or csv for scripts; markdown for CI job summaries.",
        ),
    ]
ReviewFormatOption = Annotated[
    Format,
    typer.Option(
        "--format",
        "-f",
        help="table for people (fits COLUMNS); json or csv for scripts; markdown for CI job summaries; html for "
        "one self-contained page to read, print or attach, e.g. -f html -o review.html.",
    ),
]
OutputOption = Annotated[
    Path | None, typer.Option("--output", "-o", help="Write to this file (whole or not at all) instead of stdout.")
]
DebugOption = Annotated[bool, typer.Option("--debug", help="Show the traceback of an unexpected error.")]


def _printable(message: str) -> str:
    """The message with control characters (other than newlines) and lone surrogates escaped."""
    text = message.encode("utf-8", "backslashreplace").decode("utf-8")
    return "".join(c if c == "\n" or c.isprintable() else repr(c)[1:-1] for c in text)


def _say(text: str) -> None:
    """A message on stderr, best effort: one that cannot be written never changes the exit code
    (in a process, cli.streams makes every write to stderr so; this covers stderr given by a caller)."""
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _fail(message: str, code: int) -> None:
    _say(f"cdm: error: {_printable(message)}\n")
    raise typer.Exit(code)


def option(argument: str) -> str:
    """The command-line option of an API argument: load_at -> --load-at."""
    return "--" + argument.replace("_", "-")


class Terminated(BaseException):
    """A signal that ends the process (files.ENDING_SIGNALS: TERM, HUP, QUIT, USR1, ALRM, ...), raised
    where the program stands so that `finally` clauses clean up; exit 128 + its number (143 for TERM)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _terminate(signum, frame) -> None:
    raise Terminated(signum)


def _catch_ending_signals() -> dict[int, object]:
    """A handler for every ending signal but INT (KeyboardInterrupt already) that is at its default
    action; one the caller ignores (HUP under nohup) stays ignored. Returns the previous handlers."""
    from ..io.files import ENDING_SIGNALS

    previous: dict[int, object] = {}
    try:
        for signum in sorted(ENDING_SIGNALS - {signal.SIGINT}):
            if signal.getsignal(signum) == signal.SIG_DFL:
                previous[signum] = signal.signal(signum, _terminate)
    except ValueError:  # not the main thread: leave signals alone
        pass
    return previous


def _signal_words(signum: int) -> str:
    """`terminated`, `hangup`, `quit`, `user defined signal 1`: how the system names the signal."""
    name = signal.strsignal(signum) or f"signal {signum}"
    return name[0].lower() + name[1:]


INPUT_ARGUMENTS = ("spec", "frf")  # the parameter names of the commands' input files


def _check_paths(kwargs: dict) -> None:
    """Every output of a command (`output`, `plot`) is checked against its input (`spec`, or the
    measurement `frf` of identify) before any work."""
    from ..io.files import check_outputs

    outputs = [kwargs.get("output"), kwargs.get("plot")]
    plot = kwargs.get("plot")
    if isinstance(plot, Path):
        from ..plots.figures import check_picture_path

        check_picture_path(plot)
    check_outputs([p for p in outputs if isinstance(p, Path)], [kwargs.get(name) for name in INPUT_ARGUMENTS])


def guarded(command: Callable) -> Callable:
    """Run a command: outputs checked first; CdmError -> message and exit code; SIGINT -> 130, and a
    signal that ends the process (SIGTERM, SIGHUP, ...) -> 128 + its number, temporary files removed.

    Never a traceback, unless --debug.
    """

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        previous = _catch_ending_signals()
        try:
            _check_paths(kwargs)
            # Overflow and 0/0 in extreme inputs end as NaN or inf, reported as null or "—", so
            # numpy's RuntimeWarnings would only add noise to stderr; scoped, not a global filter.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, typer.BadParameter):
            raise  # Typer's own: exit codes 0/1 and 2 with a usage message
        except ArgumentError as exc:  # named as the command line spells them: --param, not param
            _fail(exc.naming(option), exc.exit_code)
        except CdmError as exc:
            _fail(str(exc), exc.exit_code)
        except StandardOutputError as exc:  # a write to stdout not made through write_output
            try:
                _stdout_failed(exc)
            except CdmError as error:
                _fail(str(error), error.exit_code)
        except KeyboardInterrupt:
            _say("cdm: interrupted\n")
            raise typer.Exit(130) from None
        except Terminated as stop:
            _say(f"cdm: {_signal_words(stop.signum)}\n")
            raise typer.Exit(128 + stop.signum) from None
        except Exception as exc:  # a bug: say so briefly, exit 4; unless the numbers left floating point
            if kwargs.get("debug"):
                raise
            if _left_floating_point(exc):
                detail = exc.args[-1] if isinstance(exc, OverflowError) and exc.args else exc
                _fail(
                    f"the numbers leave floating point ({detail}); give the inputs in units that keep them "
                    "within double precision",
                    3,
                )
            _fail(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", 4)
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    return wrapper


# What numpy and scipy say when an infinity or a NaN, from inputs at the ends of double precision,
# reaches them: those numbers left floating point (exit 3), which is no bug of cdm (exit 4).
_NON_FINITE_WORDS = ("infs or nans", "not finite", "must have finite", "did not converge")


def _left_floating_point(exc: Exception) -> bool:
    """Float arithmetic beyond double precision (math.sqrt, ** on extreme inputs: OverflowError), or
    numpy's LinAlgError and scipy's ValueError on the infinities and NaNs it leaves."""
    if isinstance(exc, OverflowError):
        return True
    return isinstance(exc, ValueError) and any(words in str(exc).lower() for words in _NON_FINITE_WORDS)


def _stdout_failed(exc: OSError) -> None:
    """Report a failed write to stdout; point fd 1 at /dev/null so that the exit flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        pass
    if exc.errno == errno.EPIPE:
        raise typer.Exit(141)  # the reader left (`cdm ... | head`): quiet, as if killed by SIGPIPE
    raise CdmError(f"cannot write standard output: {exc.strerror or exc}")


def write_output(text: str, output: Path | None) -> None:
    """Print to stdout, or write the file whole or not at all (files.write_file)."""
    if output is None:
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except OSError as exc:
            _stdout_failed(exc)
        return
    from ..io.files import write_file

    write_file(output, text.encode("utf-8"))


def write_output_blocks(blocks: Iterable[str], output: Path | None) -> None:
    """write_output of text produced block by block (a streamed sweep): to stdout as it
    comes, or into the file whole or not at all, with nothing held in memory but one block."""
    if output is None:
        try:
            for block in blocks:
                sys.stdout.write(block)
            sys.stdout.flush()
        except OSError as exc:
            _stdout_failed(exc)
        return
    from ..io.files import write_file

    write_file(output, (block.encode("utf-8") for block in blocks))


def table_width() -> int:
    """COLUMNS when set (also for a pipe or a file), else the terminal's width, else 80."""
    import shutil

    columns = os.environ.get("COLUMNS", "").strip()
    if columns.isdigit() and int(columns) > 0:
        return max(int(columns), 20)
    try:
        if sys.stdout.isatty():
            return shutil.get_terminal_size().columns
    except (AttributeError, ValueError, OSError):
        pass
    return 80


def render_table(renderables: list, to_file: bool) -> str:
    from rich.console import Console

    from ..report.tables import fit_to_width, printable_texts

    width = table_width()
    renderables = fit_to_width(printable_texts(renderables), width)
    if not to_file:
        console = Console(highlight=False, width=width)
        try:
            for item in renderables:
                console.print(item)
            sys.stdout.flush()
        except OSError as exc:
            _stdout_failed(exc)
        except SystemExit:
            if console.quiet:  # rich's answer to a broken pipe: quiet, then SystemExit(1)
                raise typer.Exit(141) from None
            raise
        return ""
    console = Console(record=True, width=width, color_system=None, file=io.StringIO(), highlight=False)
    for item in renderables:
        console.print(item)
    return console.export_text()


def emit(data, format: Format, output: Path | None, tables: Callable, rows: list | None = None) -> None:
    """Render one result as JSON, CSV (one row per entry of `rows`, default the object itself) or tables."""
    from ..report.encode import to_csv_rows, to_json

    refuse_html(format)
    if format is Format.json:
        text = to_json(data)
    elif format is Format.csv:
        text = to_csv_rows(rows if rows is not None else [data])
    else:
        text = render_tables(tables(data), format, output)
    write_output(text, output)


def render_tables(renderables: list, format: Format, output: Path | None) -> str:
    """Tables for people, or Markdown: the text to write (empty when printed to the terminal already)."""
    refuse_html(format)
    if format is Format.markdown:
        from ..report.encode import to_markdown

        return to_markdown(renderables)
    return render_table(renderables, to_file=output is not None)


def picture_option(help_text: str):
    return typer.Option("--plot", help=help_text)


# -- the sampled controller: --sample-time, --method, --computation-delay ----------------------------
class Method(str, Enum):
    tustin = "tustin"
    zoh = "zoh"


def positive_time(value: float | None) -> float | None:
    if value is not None and not 0 < value < float("inf"):
        raise typer.BadParameter(f"{value}: the sample time must be positive and finite")
    return value


def sample_time_option(use: str, *, checked: bool = True):
    """--sample-time, s; `use` says what the command does with it. checked: a time that is not
    positive and finite is refused here (positive_time); else the API refuses it."""
    return typer.Option(
        "--sample-time", callback=positive_time if checked else None, help=f"{use}, e.g. --sample-time 1e-4."
    )


def method_option(help_text: str = "Discretization of the controller, e.g. --method zoh."):
    return typer.Option("--method", help=help_text)


ComputationDelayOption = Annotated[
    int | None,
    typer.Option(
        "--computation-delay",
        help="With --sample-time (tustin): samples from the measurement to the command's application, for "
        "the sampled controller on the drive as built (default: the spec's sampling.computation_delay, else 1; "
        "0 allowed), e.g. --computation-delay 0.",
    ),
]


def check_picture(plot: Path | None) -> None:
    if plot is not None:
        from ..plots.figures import check_picture_path

        check_picture_path(plot)


MAX_RATIOS = MAX_ORDER - 1  # gamma_1..gamma_29


def parse_ratios(text: str | None, count: int | None = None) -> list[float] | None:
    """`2.5,2,2,2` -> [2.5, 2.0, 2.0, 2.0]: positive finite ratios, gamma_1 first, at most MAX_RATIOS."""
    if text is None:
        return None
    if text.count(",") >= MAX_RATIOS:  # counted before anything is allocated
        raise typer.BadParameter(f"{text.count(',') + 1} ratios: at most {MAX_RATIOS} (order {MAX_ORDER})")
    try:
        values = [parse_number(part) for part in text.split(",")]
    except ValueError as exc:  # names the part that is not a number
        raise typer.BadParameter(f"{exc}; expected comma-separated numbers such as 2.5,2,2,2") from None
    if not all(0.0 < v < float("inf") for v in values):
        raise typer.BadParameter(f"{text!r}: every ratio must be positive and finite")
    if count is not None and len(values) != count:
        raise typer.BadParameter(f"{text!r}: m-IPD needs four positive finite ratios gamma_1..gamma_4")
    return values


def parse_orders(text: str) -> list[int]:
    """`4-10` or `4,6,8` -> the list of orders, each between 2 and MAX_ORDER, none twice.

    The bounds are checked before the list is built: `4-1000000000` allocates nothing.
    """
    wrong = typer.BadParameter(f"{text[:40]!r}: orders must lie between 2 and {MAX_ORDER}")
    if text.count(",") >= MAX_ORDER:
        raise wrong
    try:
        if "-" in text:
            low, high = (parse_whole(part) for part in text.split("-", 1))
            if not 2 <= low <= high <= MAX_ORDER:
                raise wrong
            orders = list(range(low, high + 1))
        else:
            orders = [parse_whole(part) for part in text.split(",")]
    except ValueError:
        raise typer.BadParameter(f"{text[:40]!r}: expected a range such as 4-10 or a list such as 4,6,8") from None
    if not orders or min(orders) < 2 or max(orders) > MAX_ORDER:
        raise wrong
    if len(set(orders)) != len(orders):
        raise typer.BadParameter(f"{text!r}: an order is given twice")
    return orders


def order_range(orders: str | None, start: int | None, stop: int | None, low: int, high: int) -> list[int]:
    """The orders from --from/--to (default low..high), or the list or range of --orders."""
    if orders is not None:
        if start is not None or stop is not None:
            raise typer.BadParameter("give --from/--to or a list in --orders, not both")
        return parse_orders(orders)
    first, last = low if start is None else start, high if stop is None else stop
    if not 2 <= first <= last <= MAX_ORDER:
        raise typer.BadParameter(f"--from {first} --to {last}: orders must satisfy 2 <= --from <= --to <= {MAX_ORDER}")
    return list(range(first, last + 1))


VARY_PROGRESS_FROM = 200  # a variation takes milliseconds (margins, responses), a sweep point microseconds


class Progress:
    """A progress bar on stderr for long runs. When stderr is not a terminal: nothing, or with
    lines=True a plain line once a run has taken LINES_AFTER seconds, and then every LINES_EVERY
    (a log or CI job sees that a long run is alive and how far it is)."""

    LINES_AFTER = 3.0  # s
    LINES_EVERY = 10.0  # s

    def __init__(self, total: int, label: str, minimum: int = 2000, lines: bool = False):
        import time

        self._bar = None
        self._label, self._clock = label, time.monotonic
        self._start = self._clock()
        self._next_line = self._start + self.LINES_AFTER if lines and not sys.stderr.isatty() else None
        if total >= minimum and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(console=Console(stderr=True), transient=True)
            self._task = self._bar.add_task(label, total=total)
            self._bar.start()

    def __call__(self, done: int, total: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=total)
        now = self._clock()
        if self._next_line is not None and now >= self._next_line and 0 < done < total:
            elapsed = now - self._start
            left = elapsed * (total - done) / done
            try:
                sys.stderr.write(
                    f"cdm: {self._label} {done:,} of {total:,} ({100 * done // total} %), "
                    f"{elapsed:.0f} s so far, about {left:.0f} s left\n"
                )
                sys.stderr.flush()
            except (OSError, ValueError):
                self._next_line = None  # stderr cannot be written: the work goes on
                return
            self._next_line = now + self.LINES_EVERY

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
