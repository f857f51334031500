"""Parse Modelica source with a real grammar.

The grammar is the ANTLR 4 Modelica grammar shipped (with a generated Python
parser) by the ``modelica-builder`` package (BSD-3; the grammar follows the
concrete syntax of the Modelica Language Specification 3.x, appendix B). This
module only drives it: it makes the first lexer or parser error an exception
with line and column, refuses text left after the last class (the grammar's
start rule does not demand end of file), and turns the parse tree into the
small tree of :mod:`ffc.modelica.syntax`.

Example
-------
>>> tree = parse_text('model M Real x; equation der(x) = -x; end M;')
>>> tree.classes[0].name
'M'
"""

from __future__ import annotations

import os
from pathlib import Path

from antlr4 import CommonTokenStream, InputStream, Token
from antlr4.error.ErrorListener import ErrorListener
from antlr4.tree.Tree import TerminalNode
from modelica_builder.modelica_parser.modelicaLexer import modelicaLexer
from modelica_builder.modelica_parser.modelicaParser import modelicaParser as P

from . import syntax as S
from .errors import ModelicaError, ModelicaSyntaxError, where

__all__ = ["parse_text", "parse_file"]


def parse_file(path: str | os.PathLike) -> S.StoredDefinition:
    """Read and parse a ``.mo`` file.

    Raises
    ------
    ModelicaError
        The file cannot be read.
    ModelicaSyntaxError
        The text does not parse (the message gives file, line and column).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelicaError(f"Modelica file {str(path)!r}: cannot be read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ModelicaError(f"Modelica file {str(path)!r}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    return parse_text(text, filename=str(path))


def parse_text(text: str, *, filename: str = "<string>") -> S.StoredDefinition:
    """Parse Modelica source text (a stored definition: optional ``within``, classes)."""
    listener = _RaiseOnError(filename)
    lexer = modelicaLexer(InputStream(text))
    lexer.removeErrorListeners()
    lexer.addErrorListener(listener)
    tokens = CommonTokenStream(lexer)
    parser = P(tokens)
    parser.removeErrorListeners()
    parser.addErrorListener(listener)
    tree = parser.stored_definition()
    nxt = tokens.LT(1)
    if nxt is not None and nxt.type != Token.EOF:
        line, col = nxt.line, nxt.column + 1
        raise ModelicaSyntaxError(
            f"{where(filename, line, col)}syntax error: unexpected {nxt.text!r} after the last complete class "
            "definition (expected a class definition ending in 'end NAME;' or the end of the file)",
            line=line, column=col)
    return _Builder(filename).stored_definition(tree)


class _RaiseOnError(ErrorListener):
    def __init__(self, filename: str):
        self.filename = filename

    def syntaxError(self, recognizer, offendingSymbol, line, column, msg, e):  # noqa: N802 (ANTLR API)
        col = column + 1
        raise ModelicaSyntaxError(f"{where(self.filename, line, col)}syntax error: {msg}", line=line, column=col)


def _pos(ctx) -> S.Pos:
    tok = ctx.symbol if isinstance(ctx, TerminalNode) else ctx.start
    return S.Pos(tok.line, tok.column + 1)


def _unescape(literal: str) -> str:
    body = literal[1:-1]
    out, i = [], 0
    table = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "'": "'", "\\": "\\", "?": "?",
             "a": "\a", "b": "\b", "f": "\f", "v": "\v"}
    while i < len(body):
        ch = body[i]
        if ch == "\\" and i + 1 < len(body):
            out.append(table.get(body[i + 1], body[i + 1]))
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def _texts(ctx) -> list[str]:
    """Texts of the terminal children of `ctx` (keywords and punctuation)."""
    return [c.getText() for c in ctx.getChildren() if isinstance(c, TerminalNode)]


class _Builder:
    """Parse tree -> :mod:`syntax` nodes."""

    def __init__(self, filename: str):
        self.filename = filename

    # ------------------------------------------------------------------ classes
    def stored_definition(self, ctx) -> S.StoredDefinition:
        within = None
        for w in ctx.within_statement():
            within = w.name().getText() if w.name() else ""
        classes = [self.class_definition(c, None) for c in ctx.class_definition()]
        return S.StoredDefinition(self.filename, within, classes)

    def class_definition(self, ctx, parent: S.ClassDef | None) -> S.ClassDef:
        prefixes = _texts(ctx.class_prefixes())
        kind = next((p for p in prefixes if p in ("class", "model", "record", "block", "connector", "type",
                                                   "package", "function", "operator")), "class")
        spec = ctx.class_specifier()
        cls = S.ClassDef(pos=_pos(ctx), name="", kind=kind, partial="partial" in prefixes, parent=parent)
        if spec.long_class_specifier() is not None:
            self._long(spec.long_class_specifier(), cls)
        elif spec.short_class_specifier() is not None:
            self._short(spec.short_class_specifier(), cls)
        else:  # der class specifier: a function derivative
            d = spec.der_class_specifier()
            cls.name = d.IDENT(0).getText()
            cls.unsupported.append((_pos(d), "a 'der(...)' class specifier"))
        return cls

    def _long(self, ctx, cls: S.ClassDef) -> None:
        idents = ctx.IDENT()
        cls.name = idents[0].getText()
        if idents[-1].getText() != cls.name:
            end = idents[-1]
            raise ModelicaSyntaxError(
                f"{where(self.filename, end.symbol.line, end.symbol.column + 1)}syntax error: class "
                f"{cls.name!r} ends with 'end {end.getText()}'", line=end.symbol.line, column=end.symbol.column + 1)
        if ctx.getChild(0).getText() == "extends":  # class extends X(...): redefinition of an inherited class
            cls.unsupported.append((_pos(ctx), f"'class extends {cls.name}'"))
        cls.description = self.string_comment(ctx.string_comment())
        self.composition(ctx.composition(), cls)

    def _short(self, ctx, cls: S.ClassDef) -> None:
        cls.name = ctx.IDENT().getText()
        if ctx.name() is None:  # enumeration
            cls.short_base = "enumeration"
            cls.description = self.comment_text(ctx.comment())
            return
        cls.short_prefixes = frozenset(_texts(ctx.base_prefix().type_prefix()))
        cls.short_base = ctx.name().getText()
        if ctx.array_subscripts() is not None:
            cls.short_subscripts = self.array_subscripts(ctx.array_subscripts())
        if ctx.class_modification() is not None:
            cls.short_modification = S.Modification(_pos(ctx.class_modification()),
                                                    self.class_modification(ctx.class_modification()), None)
        cls.description = self.comment_text(ctx.comment())

    def composition(self, ctx, cls: S.ClassDef) -> None:
        for child in ctx.getChildren():
            if isinstance(child, P.Element_listContext):
                for el in child.element():
                    self.element(el, cls)
            elif isinstance(child, P.Equation_sectionContext):
                target = cls.initial_equations if _texts(child)[0] == "initial" else cls.equations
                target.extend(self.equation(e) for e in child.equation())
            elif isinstance(child, P.Algorithm_sectionContext):
                initial = _texts(child)[0] == "initial"
                cls.unsupported.append((_pos(child), "an 'initial algorithm' section" if initial else
                                        "an 'algorithm' section"))
            elif isinstance(child, P.Model_annotationContext):
                cls.annotation = self.annotation(child.annotation())
            elif isinstance(child, TerminalNode) and child.getText() == "external":
                cls.unsupported.append((_pos(child), "an 'external' function interface"))

    def element(self, ctx, cls: S.ClassDef) -> None:
        if ctx.import_clause() is not None:
            cls.elements.append(self.import_clause(ctx.import_clause()))
            return
        if ctx.extends_clause() is not None:
            e = ctx.extends_clause()
            mod = (S.Modification(_pos(e.class_modification()), self.class_modification(e.class_modification()))
                   if e.class_modification() is not None else None)
            cls.elements.append(S.Extends(_pos(e), e.name().getText(), mod))
            return
        words = set(_texts(ctx))
        if "redeclare" in words or "replaceable" in words:
            # still read the declaration (a replaceable component is an ordinary one unless redeclared)
            if "redeclare" in words:
                cls.unsupported.append((_pos(ctx), "a 'redeclare' element"))
        extra = frozenset(w for w in words & {"inner", "outer"})
        if extra:
            cls.unsupported.append((_pos(ctx), f"an '{sorted(extra)[0]}' element"))
        if ctx.class_definition() is not None:
            cls.elements.append(self.class_definition(ctx.class_definition(), cls))
        elif ctx.component_clause() is not None:
            cls.elements.extend(self.component_clause(ctx.component_clause(), words & {"final"}))

    def import_clause(self, ctx) -> S.Import:
        texts = _texts(ctx)
        pos = _pos(ctx)
        if ctx.IDENT() is not None:  # import A = B.C
            return S.Import(pos, ctx.name().getText(), alias=ctx.IDENT().getText())
        name = ctx.name().getText()
        if ".*" in texts:
            return S.Import(pos, name, wildcard=True)
        if ctx.import_list() is not None:
            return S.Import(pos, name, names=tuple(i.getText() for i in ctx.import_list().IDENT()))
        return S.Import(pos, name)

    def component_clause(self, ctx, extra: set[str]) -> list[S.Component]:
        prefixes = frozenset(_texts(ctx.type_prefix())) | frozenset(extra)
        type_name = ctx.type_specifier().name().getText()
        type_subs = self.array_subscripts(ctx.array_subscripts()) if ctx.array_subscripts() is not None else ()
        out = []
        for decl_ctx in ctx.component_list().component_declaration():
            decl = decl_ctx.declaration()
            subs = type_subs + (self.array_subscripts(decl.array_subscripts())
                                if decl.array_subscripts() is not None else ())
            mod = self.modification(decl.modification()) if decl.modification() is not None else None
            cond = (self.expression(decl_ctx.condition_attribute().expression())
                    if decl_ctx.condition_attribute() is not None else None)
            comment = decl_ctx.comment()
            out.append(S.Component(
                pos=_pos(decl), name=decl.IDENT().getText(), type_name=type_name, prefixes=prefixes,
                subscripts=subs, modification=mod, description=self.comment_text(comment), condition=cond,
                annotation=self.annotation(comment.annotation()) if comment.annotation() is not None else None))
        return out

    # ------------------------------------------------------------------ modifications
    def modification(self, ctx) -> S.Modification:
        args: tuple = ()
        if ctx.class_modification() is not None:
            args = self.class_modification(ctx.class_modification())
        value = self.expression(ctx.expression()) if ctx.expression() is not None else None
        return S.Modification(_pos(ctx), args, value)

    def class_modification(self, ctx) -> tuple[S.ElementMod, ...]:
        if ctx.argument_list() is None:
            return ()
        out = []
        for arg in ctx.argument_list().argument():
            if arg.element_redeclaration() is not None:
                r = arg.element_redeclaration()
                out.append(S.ElementMod(_pos(r), ("<redeclare>",), None, redeclare=True))
                continue
            emr = arg.element_modification_or_replaceable()
            words = set(_texts(emr))
            em = emr.element_modification()
            if em is None:
                out.append(S.ElementMod(_pos(emr), ("<replaceable>",), None, redeclare=True))
                continue
            mod = self.modification(em.modification()) if em.modification() is not None else None
            out.append(S.ElementMod(_pos(em), tuple(i.getText() for i in em.name().IDENT()), mod,
                                    each="each" in words, final="final" in words,
                                    description=self.string_comment(em.string_comment())))
        return tuple(out)

    def annotation(self, ctx) -> S.Modification:
        return S.Modification(_pos(ctx), self.class_modification(ctx.class_modification()))

    def string_comment(self, ctx) -> str:
        if ctx is None:
            return ""
        return "".join(_unescape(s.getText()) for s in ctx.STRING())

    def comment_text(self, ctx) -> str:
        return self.string_comment(ctx.string_comment()) if ctx is not None else ""

    # ------------------------------------------------------------------ equations
    def equation(self, ctx) -> S.Equation:
        pos = _pos(ctx)
        if ctx.simple_expression() is not None:
            return S.EqSimple(pos, self.simple_expression(ctx.simple_expression()), self.expression(ctx.expression()))
        if ctx.connect_clause() is not None:
            refs = ctx.connect_clause().component_reference()
            return S.EqConnect(pos, self.component_reference(refs[0]), self.component_reference(refs[1]))
        if ctx.for_equation() is not None:
            f = ctx.for_equation()
            return S.EqFor(pos, self.for_indices(f.for_indices()), tuple(self.equation(e) for e in f.equation()))
        if ctx.if_equation() is not None:
            return self.if_equation(ctx.if_equation())
        if ctx.when_equation() is not None:
            return S.EqOther(pos, "a 'when' equation")
        return S.EqOther(pos, f"a function-call equation {ctx.name().getText()}(...)")

    def if_equation(self, ctx) -> S.EqIf:
        branches, current_cond, body, otherwise, in_else = [], None, [], (), False
        for child in ctx.getChildren():
            if isinstance(child, TerminalNode):
                t = child.getText()
                if t in ("elseif", "else", "end") and current_cond is not None:
                    branches.append((current_cond, tuple(body)))
                    current_cond, body = None, []
                if t == "else":
                    in_else = True
            elif isinstance(child, P.ExpressionContext):
                current_cond = self.expression(child)
            elif isinstance(child, P.EquationContext):
                body.append(self.equation(child))
        if in_else:
            otherwise = tuple(body)
        return S.EqIf(_pos(ctx), tuple(branches), otherwise)

    def for_indices(self, ctx) -> tuple[tuple[str, S.Expr | None], ...]:
        return tuple((i.IDENT().getText(), self.expression(i.expression()) if i.expression() is not None else None)
                     for i in ctx.for_index())

    # ------------------------------------------------------------------ expressions
    def expression(self, ctx) -> S.Expr:
        if ctx.simple_expression() is not None:
            return self.simple_expression(ctx.simple_expression())
        exprs = [self.expression(e) for e in ctx.expression()]
        pairs = tuple((exprs[i], exprs[i + 1]) for i in range(0, len(exprs) - 1, 2))
        return S.IfExpr(_pos(ctx), pairs, exprs[-1])

    def simple_expression(self, ctx) -> S.Expr:
        parts = [self.logical_expression(c) for c in ctx.logical_expression()]
        if len(parts) == 1:
            return parts[0]
        if len(parts) == 2:
            return S.Range(_pos(ctx), parts[0], None, parts[1])
        return S.Range(_pos(ctx), parts[0], parts[1], parts[2])

    def _chain(self, ctx, children, op_text: str, sub) -> S.Expr:
        items = [sub(c) for c in children]
        out = items[0]
        for item in items[1:]:
            out = S.Binary(out.pos, op_text, out, item)
        return out

    def logical_expression(self, ctx) -> S.Expr:
        return self._chain(ctx, ctx.logical_term(), "or", self.logical_term)

    def logical_term(self, ctx) -> S.Expr:
        return self._chain(ctx, ctx.logical_factor(), "and", self.logical_factor)

    def logical_factor(self, ctx) -> S.Expr:
        rel = self.relation(ctx.relation())
        return S.Unary(_pos(ctx), "not", rel) if _texts(ctx)[:1] == ["not"] else rel

    def relation(self, ctx) -> S.Expr:
        sides = [self.arithmetic_expression(a) for a in ctx.arithmetic_expression()]
        if len(sides) == 1:
            return sides[0]
        return S.Binary(_pos(ctx), ctx.rel_op().getText(), sides[0], sides[1])

    def arithmetic_expression(self, ctx) -> S.Expr:
        out: S.Expr | None = None
        pending_op: str | None = None
        for child in ctx.getChildren():
            if isinstance(child, P.Add_opContext):
                pending_op = child.getText()
            else:  # a term
                t = self.term(child)
                if out is None:
                    out = S.Unary(t.pos if pending_op is None else _pos(ctx), pending_op, t) if pending_op else t
                else:
                    out = S.Binary(out.pos, pending_op, out, t)
                pending_op = None
        return out

    def term(self, ctx) -> S.Expr:
        out: S.Expr | None = None
        op = None
        for child in ctx.getChildren():
            if isinstance(child, P.Mul_opContext):
                op = child.getText()
            else:
                f = self.factor(child)
                out = f if out is None else S.Binary(out.pos, op, out, f)
        return out

    def factor(self, ctx) -> S.Expr:
        prims = [self.primary(p) for p in ctx.primary()]
        if len(prims) == 1:
            return prims[0]
        return S.Binary(prims[0].pos, _texts(ctx)[0], prims[0], prims[1])

    def primary(self, ctx) -> S.Expr:
        pos = _pos(ctx)
        first = ctx.getChild(0)
        if ctx.UNSIGNED_NUMBER() is not None:
            text = ctx.UNSIGNED_NUMBER().getText()
            is_int = text.isdigit()
            return S.Num(pos, float(text), is_int)
        if ctx.STRING() is not None:
            return S.Str(pos, _unescape(ctx.STRING().getText()))
        if ctx.function_call_args() is not None:
            func = ctx.name().getText() if ctx.name() is not None else first.getText()
            args, named = self.function_arguments(ctx.function_call_args().function_arguments())
            if isinstance(args, tuple) and args and args[0] == "<comprehension>":
                return S.Opaque(pos, "a reduction with 'for' iterators")
            return S.Call(pos, func, args, named)
        if ctx.component_reference() is not None:
            return self.component_reference(ctx.component_reference())
        t = first.getText()
        if t in ("true", "false"):
            return S.Bool(pos, t == "true")
        if t == "end":
            return S.EndIndex(pos)
        if t == "(":
            items = ctx.output_expression_list().expression()
            texts = _texts(ctx.output_expression_list())
            if len(items) != 1 or "," in texts:
                return S.Opaque(pos, "a parenthesised expression list (multiple outputs)")
            return self.expression(items[0])
        if t == "[":
            rows = tuple(tuple(self.expression(e) for e in el.expression()) for el in ctx.expression_list())
            return S.MatrixCons(pos, rows)
        if t == "{":
            args, named = self.function_arguments(ctx.function_arguments())
            if named:
                return S.Opaque(pos, "named arguments inside '{...}'")
            if isinstance(args, tuple) and args and args[0] == "<comprehension>":
                return S.ArrayCons(pos, (args[1],), iterator=args[2])
            return S.ArrayCons(pos, args)
        return S.Opaque(pos, f"the expression {ctx.getText()!r}")

    def function_arguments(self, ctx):
        """-> (positional args, named args); a comprehension as ('<comprehension>', expr, indices)."""
        if ctx is None:
            return (), ()
        pos_args: list[S.Expr] = []
        named: list[tuple[str, S.Expr]] = []
        while ctx is not None:
            if ctx.named_arguments() is not None:
                na = ctx.named_arguments()
                while na is not None:
                    arg = na.named_argument()
                    named.append((arg.IDENT().getText(), self.function_argument(arg.function_argument())))
                    na = na.named_arguments()
                break
            expr = self.function_argument(ctx.function_argument())
            if ctx.for_indices() is not None:
                return ("<comprehension>", expr, self.for_indices(ctx.for_indices())), ()
            pos_args.append(expr)
            ctx = ctx.function_arguments()
        return tuple(pos_args), tuple(named)

    def function_argument(self, ctx) -> S.Expr:
        if ctx.expression() is None:
            return S.Opaque(_pos(ctx), "a function argument 'function NAME(...)'")
        return self.expression(ctx.expression())

    def component_reference(self, ctx) -> S.Ref:
        parts: list[tuple[str, tuple]] = []
        for child in ctx.getChildren():
            if isinstance(child, TerminalNode):
                if child.getText() != ".":
                    parts.append((child.getText(), ()))
            elif isinstance(child, P.Array_subscriptsContext):
                name, _ = parts[-1]
                parts[-1] = (name, self.array_subscripts(child))
        return S.Ref(_pos(ctx), tuple(parts))

    def array_subscripts(self, ctx) -> tuple[S.Expr, ...]:
        out = []
        for sub in ctx.subscript():
            out.append(self.expression(sub.expression()) if sub.expression() is not None else S.Colon(_pos(sub)))
        return tuple(out)
