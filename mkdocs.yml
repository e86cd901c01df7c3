# The documentation site: `python3 dev.py docs` builds it into out/site with --strict.
# No `nav:` on purpose: the navigation is the folders of docs/ (guide/, results/, lab/, ...),
# each page titled by its first heading, so a page added to any folder joins the site and
# cannot break the strict build.
site_name: forcetrace
site_description: Robot contour tracing with force feedback, the Purdue TR-EE 87-8 lab in software
docs_dir: docs
site_dir: out/site
theme:
  name: mkdocs
strict: true
use_directory_urls: false
exclude_docs: |
  *.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
