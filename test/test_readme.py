"""The README and docs/ stay true: set-up commands first, tables match the code, links resolve."""

from pathlib import Path
import re

import pytest

from dlgp_cbf_ros.nodes import barrier_node, controller_node, perception_node, sim_node
from dlgp_cbf_ros.nodes.parameters import format_parameter_table

REPO = Path(__file__).resolve().parent.parent
README_PATH = REPO / 'README.md'
README = README_PATH.read_text()
DOC_PAGES = [README_PATH] + sorted((REPO / 'docs').glob('*.md'))
README_MAX_LINES = 250

# The page that holds each node's generated parameter table.
PARAMETER_TABLE_PAGES = {
    sim_node: 'docs/simulator.md',
    perception_node: 'docs/perception.md',
    barrier_node: 'docs/barrier.md',
    controller_node: 'docs/controller.md',
}


def prose(markdown):
    """Return the text outside fenced and indented code blocks, with inline code removed."""
    kept, fenced, in_indented_block, previous_blank = [], False, False, True
    for line in markdown.splitlines():
        if line.startswith('```'):
            fenced = not fenced
            continue
        if fenced:
            continue
        if line.startswith('    ') and (previous_blank or in_indented_block):
            in_indented_block = True
            continue
        if line.strip():
            in_indented_block = False
        previous_blank = not line.strip()
        kept.append(line)
    return re.sub(r'`[^`]*`', '', '\n'.join(kept))


def heading_slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')


def anchors(markdown):
    """Return the anchors of every heading, numbered like GitHub's when a slug repeats."""
    found, seen, fenced = set(), {}, False
    for line in markdown.splitlines():
        if line.startswith('```'):
            fenced = not fenced
        heading = None if fenced else re.match(r'#{1,6} (.*)$', line)
        if heading:
            slug = heading_slug(heading.group(1))
            found.add(f'{slug}-{seen[slug]}' if slug in seen else slug)
            seen[slug] = seen.get(slug, 0) + 1
    return found


def link_targets(markdown):
    """Return the target of every markdown link and image outside code."""
    return re.findall(r'\]\(([^)\s]+)\)', prose(markdown))


def relative_targets(page):
    return [target for target in link_targets(page.read_text())
            if not re.match(r'[a-z][a-z0-9+.-]*:', target)]


def test_first_lines_give_the_demo_and_test_commands_and_ci_runs_the_test_command():
    first_lines = README.splitlines()[:4]
    assert any(line.strip().startswith('make demo') for line in first_lines)
    assert any(line.strip().startswith('make test') for line in first_lines)
    ci = (REPO / '.ci' / 'run').read_text()
    assert re.search(r'^make test$', ci, re.MULTILINE)


def test_readme_is_short_enough_to_read_first():
    assert len(README.splitlines()) <= README_MAX_LINES


@pytest.mark.parametrize('module', list(PARAMETER_TABLE_PAGES),
                         ids=lambda m: m.__name__.rsplit('.', 1)[1])
def test_parameter_table_in_the_docs_is_the_one_generated_from_the_node(module):
    page = REPO / PARAMETER_TABLE_PAGES[module]
    assert format_parameter_table(module.PARAMETERS) in page.read_text(), page


def test_every_image_shown_is_in_the_repository():
    images = [(page, image) for page in DOC_PAGES
              for image in re.findall(r'!\[[^\]]*\]\(([^)\s]+)\)', prose(page.read_text()))]
    assert len({page for page, _ in images}) > 1  # the README and the docs show figures
    missing = [f'{page.relative_to(REPO)}: {image}' for page, image in images
               if not (page.parent / image).is_file()]
    assert not missing


def test_every_relative_link_reaches_an_existing_file_and_heading():
    checked, broken = 0, []
    for page in DOC_PAGES:
        for target in relative_targets(page):
            path, _, anchor = target.partition('#')
            destination = (page.parent / path).resolve() if path else page
            checked += 1
            if not destination.exists():
                broken.append(f'{page.relative_to(REPO)}: {target} (no such file)')
            elif anchor and anchor not in anchors(destination.read_text()):
                broken.append(f'{page.relative_to(REPO)}: {target} (no such heading)')
    assert checked > len(DOC_PAGES)
    assert not broken


def test_readme_links_every_docs_page():
    linked = {(REPO / target.partition('#')[0]).resolve()
              for target in relative_targets(README_PATH)}
    assert [page for page in DOC_PAGES[1:] if page.resolve() not in linked] == []


@pytest.mark.parametrize('heading, slug', [
    ('Campaign: 100 random + 100 clutter worlds, every method',
     'campaign-100-random--100-clutter-worlds-every-method'),
    ('MPC-DCBF baseline (`method: mpc_dcbf`)', 'mpc-dcbf-baseline-method-mpc_dcbf'),
    ('Clearance where h = 0 (node defaults, measured)',
     'clearance-where-h--0-node-defaults-measured'),
    ("Results: the paper's experiment", 'results-the-papers-experiment'),
])
def test_heading_slugs_follow_github(heading, slug):
    assert heading_slug(heading) == slug


def test_repeated_headings_get_numbered_anchors_and_code_is_not_a_heading():
    markdown = '# Page\n## Tests\n```\n# not a heading\n```\n## Tests\n'
    assert anchors(markdown) == {'page', 'tests', 'tests-1'}


def test_links_inside_code_are_not_links():
    markdown = 'see [a](x.md) and `[b](y.md)`\n\n    [c](z.md)\n\n```\n[d](w.md)\n```\n'
    assert link_targets(markdown) == ['x.md']
