"""The JSON Schema of sweep files, defined next to their parser (``quadform.sweep.spec``): the
top-level keys, the ``random:`` keys, the distributions and the constraints are the parser's own
constants (tests/sweep/test_sweep.py checks that the two agree; ``quadform schema --sweep``
prints it)."""
from __future__ import annotations

from typing import Any

from .spec import DISTRIBUTIONS, MAX_CASES


def sweep_schema() -> dict[str, Any]:
    """The schema (draft 2020-12) of a resolved sweep file (its layers merged)."""
    schema: dict[str, Any] = {'$schema': 'https://json-schema.org/draft/2020-12/schema',
     '$id': 'https://quadform.invalid/sweep.schema.json',
     'title': 'quadform sweep',
     'description': 'A parameter sweep or Monte Carlo study over one base scenario (quadform sweep SWEEP.yaml). '
                    'Cases are grid x zip x random; each is the base scenario with --set-style overrides.',
     'type': 'object',
     'additionalProperties': False,
     'required': ['scenario'],
     'properties': {'scenario': {'type': 'string',
                                 'minLength': 1,
                                 'description': 'base scenario file, relative to the sweep file'},
                    'name': {'type': 'string',
                             'minLength': 1,
                             'description': 'sweep name (default: the file name); default output directory '
                                            'sweeps/<name>'},
                    'description': {'type': 'string'},
                    'seed': {'type': 'integer',
                             'minimum': 0,
                             'default': 0,
                             'description': 'sweep seed; case k uses SeedSequence(seed, spawn_key=(k,))'},
                    'set': {'description': 'fixed overrides applied to every case',
                            'oneOf': [{'type': 'object', 'propertyNames': {'$ref': '#/$defs/key'}},
                                      {'type': 'array', 'items': {'type': 'string', 'pattern': '^[^=]+=.*$'}}]},
                    'grid': {'description': 'keys crossed with each other (cartesian product, last key fastest)',
                             'type': 'object',
                             'minProperties': 1,
                             'propertyNames': {'$ref': '#/$defs/key'},
                             'additionalProperties': {'type': 'array', 'minItems': 1}},
                    'zip': {'description': 'keys varied together; all lists of equal length',
                            'type': 'object',
                            'minProperties': 1,
                            'propertyNames': {'$ref': '#/$defs/key'},
                            'additionalProperties': {'type': 'array', 'minItems': 1}},
                    'random': {'description': 'n random draws per grid/zip point; keys with a dot are '
                                              'parameters, each with a distribution',
                               'type': 'object',
                               'required': ['n'],
                               'properties': {'n': {'type': 'integer',
                                                    'minimum': 1,
                                                    'maximum': MAX_CASES,
                                                    'description': 'number of draws (grid x zip x n at most '
                                                                   f'{MAX_CASES} cases)'},
                                              'seed': {'type': 'integer',
                                                       'minimum': 0,
                                                       'description': 'alternative place for the sweep seed'},
                                              'max_tries': {'type': 'integer',
                                                            'minimum': 1,
                                                            'default': 1000,
                                                            'description': 'redraws per case to satisfy the '
                                                                           'constraints'},
                                              'design': {'enum': ['pseudo', 'sobol', 'lhs'],
                                                         'default': 'pseudo',
                                                         'description': 'quasi-random design of the n draws'},
                                              'same_draws': {'type': 'boolean',
                                                             'default': False,
                                                             'description': 'every grid/zip point takes the same n '
                                                                            'draws (case k has the seed of case k mod n)'}},
                               'patternProperties': {'\\.': {'$ref': '#/$defs/distribution'}},
                               'additionalProperties': False},
                    'solo': {'type': 'boolean', 'default': False,
                             'description': 'run each follower of the formation: section on its own (the others '
                                            'removed), so that one follower leaving the range does not censor the others'},
                    'seed_keys': {'description': 'keys set to the case seed (mod 2**31), e.g. the seed of a '
                                                 'random disturbance',
                                  'type': 'array',
                                  'items': {'$ref': '#/$defs/key'}},
                    'constraints': {'description': 'conditions on each case at t = start; random draws that '
                                                   'violate one are drawn again',
                                    'type': 'array',
                                    'items': {'oneOf': [{'$ref': '#/$defs/constraint'},
                                                        {'type': 'object',
                                                         'additionalProperties': False,
                                                         'required': ['require'],
                                                         'properties': {'require': {'$ref': '#/$defs/constraint'}}}]}}},
     '$defs': {'key': {'type': 'string',
                       'pattern': '^[A-Za-z_*?\\[\\]][A-Za-z0-9_*?\\[\\]]*(\\.[A-Za-z_][A-Za-z0-9_]*)+$',
                       'description': 'override path as for --set: block.param, block.inner.param (glob on the '
                                      'first part), time.stop, ...'},
               'number': {'anyOf': [{'type': 'number'},
                                    {'type': 'string', 'description': 'arithmetic expression such as 2*pi'}]},
               'numbers': {'anyOf': [{'$ref': '#/$defs/number'},
                                     {'type': 'array', 'minItems': 1, 'items': {'$ref': '#/$defs/number'}}]},
               'pair': {'type': 'array', 'minItems': 2, 'maxItems': 2, 'items': {'$ref': '#/$defs/numbers'}},
               'reference': {'type': 'string',
                             'pattern': '\\.',
                             'description': 'block.output (evaluated at the start time; the output must not '
                                            "depend on the block's inputs) or block.param"},
               'bound': {'anyOf': [{'$ref': '#/$defs/number'}, {'$ref': '#/$defs/reference'}]},
               'distribution': {'type': 'object',
                                'properties': {'size': {'type': 'integer',
                                                        'minimum': 1,
                                                        'description': 'draw a list of this many values '
                                                                       '(uniform, normal)'}},
                                'oneOf': [{'required': ['uniform'],
                                           'properties': {'uniform': {'$ref': '#/$defs/pair',
                                                                      'description': '[low, high], numbers or '
                                                                                     'per-component lists'}}},
                                          {'required': ['normal'],
                                           'properties': {'normal': {'$ref': '#/$defs/pair',
                                                                     'description': '[mean, std]'}}},
                                          {'required': ['choice'],
                                           'properties': {'choice': {'type': 'array', 'minItems': 1}}},
                                          {'required': ['factor'],
                                           'properties': {'factor': {'$ref': '#/$defs/pair',
                                                                     'description': 'nominal value (from the '
                                                                                    'base scenario) times U(low, '
                                                                                    'high), per component'}}},
                                          {'required': ['uniform_ball'],
                                           'properties': {'uniform_ball': {'type': 'object',
                                                                           'additionalProperties': False,
                                                                           'required': ['center', 'radius'],
                                                                           'properties': {'center': {'oneOf': [{'$ref': '#/$defs/reference'},
                                                                                                               {'type': 'array',
                                                                                                                'items': {'$ref': '#/$defs/number'}}]},
                                                                                          'radius': {'oneOf': [{'$ref': '#/$defs/number'},
                                                                                                               {'type': 'array',
                                                                                                                'minItems': 2,
                                                                                                                'maxItems': 2,
                                                                                                                'items': {'$ref': '#/$defs/number'}}],
                                                                                                     'description': 'r '
                                                                                                                    '(ball) '
                                                                                                                    'or '
                                                                                                                    '[r_min, '
                                                                                                                    'r_max] '
                                                                                                                    '(shell)'}}}}}],
                                'propertyNames': {'enum': ['uniform',
                                                           'normal',
                                                           'choice',
                                                           'factor',
                                                           'uniform_ball',
                                                           'size']}},
               'constraint': {'type': 'object',
                              'minProperties': 1,
                              'maxProperties': 1,
                              'properties': {'distance': {'type': 'object',
                                                          'additionalProperties': False,
                                                          'required': ['between', 'within'],
                                                          'description': 'lo < |A - B| < hi (open interval, as '
                                                                         'Assumption 2)',
                                                          'properties': {'between': {'type': 'array',
                                                                                     'minItems': 2,
                                                                                     'maxItems': 2,
                                                                                     'items': {'$ref': '#/$defs/reference'}},
                                                                         'within': {'type': 'array',
                                                                                    'minItems': 2,
                                                                                    'maxItems': 2,
                                                                                    'items': {'$ref': '#/$defs/bound'}}}},
                                             'value': {'type': 'object',
                                                       'additionalProperties': False,
                                                       'required': ['of'],
                                                       'description': 'min <= A[index] <= max (inclusive; '
                                                                      'without index: every component)',
                                                       'properties': {'of': {'$ref': '#/$defs/reference'},
                                                                      'index': {'type': 'integer', 'minimum': 0},
                                                                      'min': {'$ref': '#/$defs/bound'},
                                                                      'max': {'$ref': '#/$defs/bound'}}}},
                              'additionalProperties': False}}}
    props = schema["properties"]
    schema["$defs"]["distribution"]["propertyNames"] = {"enum": [*DISTRIBUTIONS, "size"]}
    props["extends"] = {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}],
                        "description": "base sweep file(s), relative to this file (the scenario loader's layering)"}
    return schema
